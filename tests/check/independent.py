"""The catalogued mistakes planted in another implementation: the scalar reference tracer.

``tests/reference_tracer.py`` reads the contract independently (textbook quadratics,
epsilon offsets, one ray at a time). :func:`plant` renders a scene with it, with one
mistake of shared/MISTAKES.md made the way a student would make it in that code: a line of
its shading changed, its offsets set to 0, its samples moved, its image flipped or
encoded. The check has never seen these images: they test that it reasons about the
mistakes rather than matching this renderer's own renders.
"""

from __future__ import annotations

import contextlib
import inspect

import numpy as np

from tests import reference_tracer as rt

# Mistakes made by changing one line of the reference tracer's shading: (old, new).
EDITS = {
    "no-ambient": ("colour = mat.ma * c * world.ambient", "colour = 0.0 * c"),
    "no-falloff": ("col / (dist + dead) ** falloff", "col"),
    "blinn-specular": (
        "highlight = max(-float(r @ u), 0.0) ** mat.msp",
        "h = (to_light - u) / np.linalg.norm(to_light - u); "
        "highlight = max(float(n @ h), 0.0) ** mat.msp",
    ),
    "no-reflection": ("if mat.mr > 0.0:", "if False:"),
    "specular-always-white": (
        "specular = mat.msm * c + (1.0 - mat.msm) * np.ones(3)",
        "specular = np.ones(3)",
    ),
    "directional-reversed": ("(-direc, col, None)", "(direc, col, None)"),
}


def _edited_radiance(old: str, new: str):
    """The reference tracer's ``_radiance`` with one line of its source changed."""
    source = inspect.getsource(rt._radiance)
    assert old in source, old
    namespace = vars(rt).copy()
    exec(source.replace(old, new), namespace)  # our own test code, one line edited
    return namespace["_radiance"]


@contextlib.contextmanager
def _patched(**changes):
    saved = {name: getattr(rt, name) for name in changes}
    try:
        for name, value in changes.items():
            setattr(rt, name, value)
        yield
    finally:
        for name, value in saved.items():
            setattr(rt, name, value)


def _linear_normal(self, p, index):
    """normals-not-inverse-transpose: the linear part applied to the object-space normal."""
    n = np.linalg.inv(self.inverse) @ (self.inverse @ (p - self.offset))
    return n / np.linalg.norm(n)


def plant(scene, name: str | None, size: tuple[int, int], spp: int = 4) -> np.ndarray:
    """The float image of ``scene`` with mistake ``name`` (None: none) made in the oracle."""
    k = round(spp**0.5)
    render = rt.render_reference
    if name is None:
        return render(scene, size=size, spp=spp)
    if name in EDITS:
        radiance = _edited_radiance(*EDITS[name])
        with _patched(_radiance=radiance):
            # The edited copy recurses through its own namespace's _radiance.
            radiance.__globals__["_radiance"] = radiance
            return render(scene, size=size, spp=spp)
    if name == "no-shadows":
        with _patched(_light_share=lambda *args: 1.0):
            return render(scene, size=size, spp=spp)
    if name == "normals-not-inverse-transpose":
        with _patched_attribute(rt._Ball, "normal", _linear_normal):
            return render(scene, size=size, spp=spp)
    if name == "no-ray-offset":
        lift, share = rt._lift, rt._light_share

        def crossing(*args):
            # Only the rays a hit spawns start at the point; a transparent shadow ray
            # still steps past each surface it crosses, or it would cross it forever.
            with _patched(_lift=lift):
                return share(*args)

        with _patched(_lift=lambda p: 0.0, _light_share=crossing, _TMIN=0.0):
            return render(scene, size=size, spp=spp)
    if name == "samples-at-corners":
        return render(scene, size=size, spp=spp, shift=(-0.5 / k, -0.5 / k))
    if name == "flipped-vertical":
        return render(scene, size=size, spp=spp)[::-1]
    if name == "gamma-encoded":
        return np.maximum(render(scene, size=size, spp=spp), 0.0) ** (1 / 2.2)
    raise ValueError(f"no independent plant for {name}")


@contextlib.contextmanager
def _patched_attribute(owner, name, value):
    saved = getattr(owner, name)
    setattr(owner, name, value)
    try:
        yield
    finally:
        setattr(owner, name, saved)
