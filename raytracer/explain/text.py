"""The ray tree of a pixel as text for people, the course's formula with its numbers.

Every number shown is the renderer's (the terms) or an input of its formula (the
coefficients, the colour C, the intensity I, the cosines); the products are
printed next to the terms they make, so that a student can check them by hand.
The cosine of a highlight, ``max(-r.u, 0)``, is worked out here from the
recorded ``n``, ``l`` and ``u`` with :func:`raytracer.integrator.shading.mirror_direction`,
for the display only.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from raytracer.explain.tree import LightTerm, Node, PixelTree
from raytracer.integrator import shading


def format_tree(tree: PixelTree, source: str = "") -> str:
    """The whole explanation of a pixel, one line per fact, ending in a newline."""
    x, y = tree.pixel
    k = math.isqrt(tree.spp)
    head = f"pixel {x},{y}" + (f" of {source}" if source else "")
    lines = [f"{head}: {tree.spp} sample(s), depth {tree.depth}"]
    for node in tree.samples:
        i, j = node.sample % k, node.sample // k
        lines.append(f"sample {node.sample} (column {i}, row {j} of the pixel's {k}x{k}):")
        lines.extend(_node(node, "  ", tree.ambient_light))
    lines.append(
        f"pixel colour = mean of the {len(tree.samples)} sample colours = {_rgb(tree.color)}"
    )
    r, g, b = (int(v) for v in tree.rgb8)
    lines.append(f"8-bit value = round(clip(colour, 0, 1) x 255) = ({r}, {g}, {b})")
    return "\n".join(lines) + "\n"


def _node(node: Node, pad: str, ambient_light: NDArray) -> list[str]:
    if node.hit is None:
        return [f"{pad}miss: nothing hit; colour 0"]
    hit, mat = node.hit, node.material
    what = f"{hit.kind} {hit.part} of " if hit.kind == "triangle" else ""
    where = f" at {hit.where}" if hit.where else ""
    target = f" ({what}{hit.target})" if hit.target else ""
    out = [
        f"{pad}hit {hit.name}{target}{where}, t = {_num(hit.t)}",
        f"{pad}  point {_vec(hit.point)}, normal {_vec(hit.normal)}, material {mat.name}",
        f"{pad}  ambient  ma·C·A = {_num(mat.ma)} × {_rgb(mat.color)} × {_rgb(ambient_light)}"
        f" = {_rgb(node.ambient)}",
    ]
    for light in node.lights:
        out.extend(_light(light, node, pad + "  "))
    for label, weight, child in (
        ("reflected", mat.mr, node.reflected),
        ("transmitted", mat.mt, node.transmitted),
    ):
        if child is not None:
            out.append(f"{pad}  {label} ray, weight m{label[0]} = {_num(weight)}:")
            out.extend(_node(child, pad + "    ", ambient_light))
        elif weight > 0:
            out.append(
                f"{pad}  {label} ray (m{label[0]} = {_num(weight)}): not traced (depth limit)"
            )
    out.append(
        f"{pad}  colour = ambient + Σ(diffuse + specular) + mr × reflected + mt × transmitted"
        f" = {_rgb(node.color)}"
    )
    return out


def _light(light: LightTerm, node: Node, pad: str) -> list[str]:
    mat, hit = node.material, node.hit
    where = f", {light.where}" if light.where else ""
    head = f"{pad}light {light.name} ({light.kind}{where}): "
    if light.samples == 1:
        cos = float(light.cos_nl[0])
        if cos <= 0:
            return [f"{head}below the horizon (l·n = {_num(cos)}): adds nothing"]
        if not (mat.ml > 0 or mat.ms > 0):
            return [f"{head}ml = ms = 0: adds nothing"]
        if light.passed[0] == 0:
            blocker = light.blocker[0] or light.through[0]
            return [f"{head}in shadow" + (f", blocked by {blocker}" if blocker else "")]
        seen = "visible"
        if light.passed[0] < 1:
            seen = f"through {light.through[0] or 'glass'}, {_num(light.passed[0])} passes"
        intensity = light.intensity[:, 0] * light.passed[0]
        cos_rv = _cos_rv(light.to_light[:, 0], hit.normal, hit.view)
        s = shading.specular_color(mat.color, msm=mat.msm)
        out = [f"{head}{seen}, I = {_rgb(intensity)}"]
        if mat.ml:
            out.append(
                f"{pad}  diffuse  ml·C·I·max(l·n,0) = {_num(mat.ml)} × {_rgb(mat.color)} × "
                f"{_rgb(intensity)} × {_num(cos)} = {_rgb(light.diffuse)}"
            )
        if mat.ms:
            out.append(
                f"{pad}  specular ms·S·I·max(-r·u,0)^msp = {_num(mat.ms)} × {_rgb(s)} × "
                f"{_rgb(intensity)} × {_num(cos_rv)}^{_num(mat.msp)} = {_rgb(light.specular)}"
            )
        return out
    n = light.samples
    reach = int(np.count_nonzero(light.passed > 0))
    below = int(np.count_nonzero(light.cos_nl <= 0))
    parts = [f"{reach} of {n} samples reach the point"]
    if below:
        parts.append(f"{below} below the horizon")
    umbra = int(np.count_nonzero(~light.traced & (light.cos_nl > 0) & (light.passed == 0)))
    if umbra and (mat.ml > 0 or mat.ms > 0):
        # raytracer.lights.penumbra decides these without shadow rays: a blocker hides the light.
        parts.append(f"{umbra} in the umbra of a blocker (known without shadow rays)")
    blocked = [b or c for b, c in zip(light.blocker, light.through, strict=True)]
    for what, names, counts in (
        ("blocked by", blocked, light.traced & (light.passed == 0)),
        ("through", light.through, light.passed > 0),
    ):
        names = [b for b, c in zip(names, counts, strict=True) if b and c]
        if names:
            parts.append(
                f"{what} " + ", ".join(f"{b} ({names.count(b)})" for b in sorted(set(names)))
            )
    out = [head + "; ".join(parts) + f"; visibility {_num(light.visibility)}"]
    weight = light.intensity * light.passed  # each sample's I times what passes, (3, N)
    lambert = (weight * np.clip(light.cos_nl, 0.0, 1.0)).sum(axis=1)
    cos_rv = np.array([_cos_rv(light.to_light[:, k], hit.normal, hit.view) for k in range(n)])
    with np.errstate(under="ignore"):
        highlight = (weight * np.power(cos_rv, mat.msp)).sum(axis=1)
    s = shading.specular_color(mat.color, msm=mat.msm)
    if mat.ml:
        out.append(
            f"{pad}  diffuse  ml·C·Σ I·max(l·n,0) = {_num(mat.ml)} × {_rgb(mat.color)} × "
            f"{_rgb(lambert)} = {_rgb(light.diffuse)}"
        )
    if mat.ms:
        out.append(
            f"{pad}  specular ms·S·Σ I·max(-r·u,0)^msp = {_num(mat.ms)} × {_rgb(s)} × "
            f"{_rgb(highlight)} (msp {_num(mat.msp)}) = {_rgb(light.specular)}"
        )
    return out


def _cos_rv(to_light: NDArray, normal: NDArray, view: NDArray) -> float:
    """``max(-r.u, 0)`` clamped to 1, r the direction to the light mirrored about n."""
    r = shading.mirror_direction(to_light, normal)
    return float(np.clip(-np.dot(r, view), 0.0, 1.0))


def _num(v: float) -> str:
    return f"{float(v):.4g}"


def _vec(v: NDArray) -> str:
    return "(" + ", ".join(_num(c) for c in v) + ")"


def _rgb(v: NDArray) -> str:
    """A colour: one number when its channels are equal, else a triple."""
    v = np.asarray(v, dtype=np.float64)
    return _num(v[0]) if v[0] == v[1] == v[2] else _vec(v)
