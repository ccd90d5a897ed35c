"""A deliberately simple, scalar reference implementation of SPEC.md sections 1-3 and 5.

This module is a test oracle: an independent second reading of the rendering contract,
to be compared with the vectorised renderer. It uses the project's scene *parser* and
*model* (:mod:`raytracer.scene`) but nothing else of the package: placement, camera,
intersection and shading are re-derived here from SPEC.md alone, one ray at a time, in
plain float64 Python, so that a disagreement points at a bug in one of the two.

Simplifications, on purpose:

* Self-intersection is avoided with a plain *relative* epsilon, not with the robust
  scheme SPEC.md asks of the renderer: spawned rays start at ``p + n * 1e-7 * max(1, |p|)``
  (``n`` facing the side the ray leaves to) and hits count only for
  ``t > 1e-9 * max(1, |origin|)`` (``t`` in units of length: directions are normalised);
  a point-light shadow ray only counts hits with ``t < (1 - 1e-9) * distance``. Sphere hits
  use the textbook quadratic formula. This is right for well-conditioned scenes only (no
  grazing rays, no seams of huge wall spheres, no tiny spheres far away). Where two
  spheres give the very same t (a ray exactly on a seam) the one placed first wins.
* Only spheres. A mesh (``Include``) in the rendered group raises NotImplementedError;
  spot lights (the course's unimplemented type) contribute nothing.
* No jitter: samples sit on the regular k x k grid of SPEC.md section 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from raytracer.scene.model import Camera, Group, Light, LightKind, Mesh, Scene, Sphere, Transform

__all__ = ["instance_matrix", "render_reference", "trace_reference", "transform_matrix"]

_OFFSET = 1e-7  # spawn offset along the normal, relative to max(1, |p|)
_TMIN = 1e-9  # smallest accepted hit distance, relative to max(1, |origin|)


def transform_matrix(transform: Transform) -> np.ndarray:
    """Return the 4x4 matrix of one ``T``, ``S``, ``R`` or ``Xform`` (SPEC.md section 1)."""
    v = transform.values
    m = np.eye(4)
    if transform.kind == "T":
        m[:3, 3] = v
    elif transform.kind == "S":
        m[:3, :3] = np.diag(v)
    elif transform.kind == "R":
        # Rodrigues: R = cos I + sin [k]x + (1 - cos) k k^T turns counter-clockwise
        # about k when looking down k towards the origin (right-hand rule).
        angle = math.radians(v[0])
        k = np.array(v[1:4], dtype=float)
        k = k / np.linalg.norm(k)
        cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        c, s = math.cos(angle), math.sin(angle)
        m[:3, :3] = c * np.eye(3) + s * cross + (1.0 - c) * np.outer(k, k)
    elif transform.kind == "Xform":
        m = np.array(v, dtype=float).reshape(4, 4)  # row-major, as written
    else:
        raise ValueError(f"unknown transform kind {transform.kind!r}")
    return m


def instance_matrix(transforms: tuple[Transform, ...]) -> np.ndarray:
    """Compose an instance's transforms: the first listed acts on the object first."""
    m = np.eye(4)
    for transform in transforms:
        m = transform_matrix(transform) @ m
    return m


def _apply(m: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Map a point by the affine part (top three rows) of ``m``."""
    return m[:3, :3] @ point + m[:3, 3]


@dataclass
class _Ball:
    """A placed sphere: the unit sphere mapped by the affine ``linear @ x + offset``."""

    inverse: np.ndarray  # inverse of the 3x3 linear part
    offset: np.ndarray
    color: np.ndarray
    ma: float
    ml: float
    ms: float
    msp: float
    msm: float
    mr: float


@dataclass
class _World:
    balls: list[_Ball]
    points: list[tuple[np.ndarray, np.ndarray, float, float]]  # position, colour, falloff, dead
    directionals: list[tuple[np.ndarray, np.ndarray]]  # travel direction (unit), colour
    ambient: np.ndarray
    camera: tuple[np.ndarray, ...] | None = None  # eye, LL, LR, UL, UR


def _build_world(scene: Scene) -> _World:
    """Walk the Render group depth-first in file order, placing everything it holds."""
    world = _World([], [], [], np.zeros(3))
    defs = scene.definitions

    def walk(group: Group, parent: np.ndarray) -> None:
        for inst in group.instances:
            m = parent @ instance_matrix(inst.transforms)  # nested groups: parent x child
            target = defs[inst.target]
            if isinstance(target, Group):
                walk(target, m)
            elif isinstance(target, Mesh):
                raise NotImplementedError("the reference tracer does not do meshes")
            elif isinstance(target, Sphere):
                # Fold the radius into the map, so that intersection is with the unit sphere.
                m = m @ np.diag([target.radius, target.radius, target.radius, 1.0])
                mat = defs[target.material]
                world.balls.append(
                    _Ball(
                        np.linalg.inv(m[:3, :3]),
                        m[:3, 3].copy(),
                        np.array(mat.color, dtype=float),
                        mat.ma,
                        mat.ml,
                        mat.ms,
                        mat.msp,
                        mat.msm,
                        mat.mr,
                    )
                )
            elif isinstance(target, Light):
                place_light(target, m)
            elif isinstance(target, Camera):
                c = target
                corners = [(c.l, c.b), (c.r, c.b), (c.l, c.t), (c.r, c.t)]  # LL LR UL UR
                eye = _apply(m, np.zeros(3))
                world.camera = (eye, *(_apply(m, np.array([x, y, -c.n])) for x, y in corners))

    def place_light(light: Light, m: np.ndarray) -> None:
        color = np.array(light.color, dtype=float)
        if light.kind is LightKind.AMBIENT:
            world.ambient = world.ambient + color
        elif light.kind is LightKind.POINT:
            world.points.append((_apply(m, np.zeros(3)), color, light.falloff, light.deaddistance))
        elif light.kind is LightKind.DIRECTIONAL:
            direction = m[:3, :3] @ np.array([0.0, 0.0, -1.0])  # a vector: w = 0, no translation
            world.directionals.append((direction / np.linalg.norm(direction), color))
        # LightKind.SPOT: the course never implemented it; it contributes nothing.

    root = defs[scene.render]
    if not isinstance(root, Group):
        raise ValueError(f"Render target {scene.render!r} is not a group")
    walk(root, np.eye(4))
    return world


def _nearest(
    world: _World, origin: np.ndarray, u: np.ndarray, tmax: float = math.inf
) -> tuple[float, _Ball] | None:
    """Return the nearest hit ``(t, ball)`` of the unit-direction ray with tmin < t < tmax."""
    tmin = _TMIN * max(1.0, float(np.linalg.norm(origin)))
    best: tuple[float, _Ball] | None = None
    for ball in world.balls:
        # Into the unit sphere's frame; the local direction is not unit, so t stays world t.
        o = ball.inverse @ (origin - ball.offset)
        d = ball.inverse @ u
        a, b, c = d @ d, 2.0 * (o @ d), o @ o - 1.0
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            continue
        root = math.sqrt(disc)
        for t in ((-b - root) / (2.0 * a), (-b + root) / (2.0 * a)):
            if tmin < t < tmax:
                if best is None or t < best[0]:
                    best = (t, ball)
                break  # the smaller root is the first one on the ray
    return best


def _radiance(world: _World, origin: np.ndarray, direction: np.ndarray, bounce: int, depth: int):
    """Colour seen along a ray (SPEC.md section 3), recursing for mirror bounces."""
    u = direction / np.linalg.norm(direction)
    hit = _nearest(world, origin, u)
    if hit is None:
        return np.zeros(3)
    t, ball = hit
    p = origin + t * u
    # Normal of the unit sphere at the local point, carried by the inverse transpose.
    n = ball.inverse.T @ (ball.inverse @ (p - ball.offset))
    n = n / np.linalg.norm(n)
    if n @ u > 0.0:
        n = -n  # the ray arrived from inside: face the ray
    spawn = p + n * _OFFSET * max(1.0, float(np.linalg.norm(p)))
    c = ball.color
    specular = ball.msm * c + (1.0 - ball.msm) * np.ones(3)
    colour = ball.ma * c * world.ambient

    # Each light as (l, I, shadow target): l towards the light, target None = at infinity.
    lights = [(-direc, col, None) for direc, col in world.directionals]
    for pos, col, falloff, dead in world.points:
        dist = float(np.linalg.norm(pos - p))
        if dist > 0.0:  # a light exactly on the surface has no direction
            lights.append(((pos - p) / dist, col / (dist + dead) ** falloff, pos))
    for to_light, intensity, target in lights:
        nl = float(n @ to_light)
        if nl <= 0.0:
            continue
        if target is None:
            if _nearest(world, spawn, to_light) is not None:
                continue
        else:
            reach = float(np.linalg.norm(target - spawn))
            if _nearest(world, spawn, (target - spawn) / reach, (1.0 - 1e-9) * reach) is not None:
                continue
        r = -to_light + 2.0 * nl * n
        # Python's 0.0 ** 0.0 is 1.0, which is the contract's x^0 = 1.
        highlight = max(-float(r @ u), 0.0) ** ball.msp
        colour = colour + ball.ml * c * intensity * nl + ball.ms * specular * intensity * highlight

    if ball.mr > 0.0 and bounce < depth:
        mirror = u - 2.0 * (u @ n) * n
        colour = colour + ball.mr * _radiance(world, spawn, mirror, bounce + 1, depth)
    return colour


def trace_reference(scene: Scene, origin, direction, depth: int = 3) -> np.ndarray:
    """Return the colour seen along one primary ray (bounce count 0).

    Parameters
    ----------
    scene : Scene
        A parsed scene; its Render group is placed.
    origin, direction : array_like
        The ray, world coordinates; the direction need not be unit length.
    depth : int
        The mirror-bounce limit (0: no bounces).

    Returns
    -------
    numpy.ndarray
        Shape (3,), float64, unclipped.
    """
    world = _build_world(scene)
    return _radiance(world, np.asarray(origin, float), np.asarray(direction, float), 0, depth)


def render_reference(
    scene: Scene, *, size: tuple[int, int] = (512, 512), spp: int = 4, depth: int = 3
) -> np.ndarray:
    """Render a scene per SPEC.md sections 2-3, one sample at a time.

    Parameters
    ----------
    scene : Scene
        A parsed scene.
    size : tuple of int
        ``(W, H)`` in pixels.
    spp : int
        Samples per pixel, a perfect square k*k (SPEC.md counts k per pixel edge).
    depth : int
        The mirror-bounce limit.

    Returns
    -------
    numpy.ndarray
        Shape (H, W, 3), float64, unclipped, row 0 at the top.
    """
    k = math.isqrt(spp)
    if k < 1 or k * k != spp:
        raise ValueError(f"spp must be a perfect square (k*k samples), got {spp}")
    width, height = size
    world = _build_world(scene)
    if world.camera is None:
        raise ValueError("the rendered group holds no camera")
    eye, ll, lr, ul, ur = world.camera
    image = np.zeros((height, width, 3))
    for y in range(height):
        for x in range(width):
            total = np.zeros(3)
            for j in range(k):
                for i in range(k):
                    u = (x + (i + 0.5) / k) / width
                    v = 1.0 - (y + (j + 0.5) / k) / height
                    target = (1 - u) * ((1 - v) * ll + v * ul) + u * ((1 - v) * lr + v * ur)
                    total += _radiance(world, eye, target - eye, 0, depth)
            image[y, x] = total / (k * k)  # box filter: the plain mean
    return image
