"""A deliberately simple, scalar reference implementation of SPEC.md sections 1-3, 5 and 6.

This module is a test oracle: an independent second reading of the rendering contract,
to be compared with the vectorised renderer. It uses the project's scene *parser* and
*model* (:mod:`raytracer.scene`), and its OBJ reader (:func:`raytracer.scene.obj.read_obj`,
tested on its own), but nothing else of the package: placement, camera, intersection and
shading are re-derived here from SPEC.md alone, one ray at a time, in plain float64 Python,
so that a disagreement points at a bug in one of the two.

Simplifications, on purpose:

* Self-intersection is avoided with a plain *relative* epsilon, not with the robust
  scheme SPEC.md asks of the renderer: spawned rays start at ``p + n * 1e-7 * max(1, |p|)``
  (``n`` facing the side the ray leaves to) and hits count only for
  ``t > 1e-9 * max(1, |origin|)`` (``t`` in units of length: directions are normalised);
  a point-light shadow ray only counts hits with ``t < (1 - 1e-9) * distance``. Sphere hits
  use the textbook quadratic formula. This is right for well-conditioned scenes only (no
  grazing rays, no seams of huge wall spheres, no tiny spheres far away). Where two
  surfaces give the very same t (a ray exactly on a seam or a mesh edge) the one placed
  first wins, and within a mesh the first triangle of the file.
* Triangles (SPEC.md section 6) use the textbook Moller-Trumbore test in float64, with
  inclusive edges (``u, v >= 0``, ``u + v <= 1``), so a ray exactly through an edge hits
  both triangles there up to rounding; it is not watertight (rounding may, rarely, let a
  ray slip between two triangles), unlike the renderer's test. A ray within 1e-12 rad of a
  triangle's plane (``|cos|`` to its normal below 1e-12) does not hit it, and slivers whose
  corner angle has a sine below 1e-12 are dropped: their normal would be rounding noise.
  The spawn offset and ``t`` bounds above apply unchanged; the offset, along the face
  normal, lifts a spawned ray off the triangle's plane, so it cannot hit its own triangle
  (it could meet a neighbour across a concave edge within ~1e-7: edge pixels only).
  Normals are the flat face normals; the renderer's optional smooth shading is not covered.
* Spot lights (the course's unimplemented type) contribute nothing.
* No jitter: samples sit on the regular k x k grid of SPEC.md section 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from raytracer.scene.model import (
    Camera,
    Group,
    Light,
    LightKind,
    Material,
    Mesh,
    Scene,
    Sphere,
    Transform,
)
from raytracer.scene.obj import read_obj

__all__ = [
    "SURFACES",
    "instance_matrix",
    "render_reference",
    "trace_reference",
    "transform_matrix",
]

_OFFSET = 1e-7  # spawn offset along the normal, relative to max(1, |p|)
_TMIN = 1e-9  # smallest accepted hit distance, relative to max(1, |origin|)
_FLAT = 1e-12  # a sine or cosine below this is a degenerate triangle or a grazing ray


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
    material: Material

    def nearest(self, origin, u, tmin, tmax) -> tuple[float, int] | None:
        """The first hit ``(t, 0)`` of a unit-direction ray with ``tmin < t < tmax``."""
        # Into the unit sphere's frame; the local direction is not unit, so t stays world t.
        o = self.inverse @ (origin - self.offset)
        d = self.inverse @ u
        a, b, c = d @ d, 2.0 * (o @ d), o @ o - 1.0
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            return None
        root = math.sqrt(disc)
        for t in ((-b - root) / (2.0 * a), (-b + root) / (2.0 * a)):
            if tmin < t < tmax:
                return t, 0  # the smaller root is the first one on the ray
        return None

    def normal(self, p: np.ndarray, index: int) -> np.ndarray:
        """The outward unit normal at ``p``."""
        # Normal of the unit sphere at the local point, carried by the inverse transpose.
        n = self.inverse.T @ (self.inverse @ (p - self.offset))
        return n / np.linalg.norm(n)


@dataclass
class _Mesh:
    """The placed triangles of one mesh instance: corner ``v0`` and edges ``e1, e2``, (F, 3)."""

    v0: np.ndarray
    e1: np.ndarray  # v1 - v0
    e2: np.ndarray  # v2 - v0
    normals: np.ndarray  # unit (e1 x e2), the geometric face normals
    twice_area: np.ndarray  # |e1 x e2|, (F,)
    material: Material

    def nearest(self, origin, u, tmin, tmax) -> tuple[float, int] | None:
        """The first hit ``(t, triangle)`` of a unit-direction ray with ``tmin < t < tmax``."""
        # Moller-Trumbore, every triangle at once: t, b1, b2 solve o + t u = v0 + b1 e1 + b2 e2
        # by Cramer's rule, with det = e1 . (u x e2) = -u . (e1 x e2).
        pvec = np.cross(u, self.e2)
        det = np.einsum("ij,ij->i", self.e1, pvec)
        # |det| = |cos(u, n)| |e1 x e2|: skip rays (nearly) in a triangle's plane.
        facing = np.abs(det) > _FLAT * self.twice_area
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=facing)
        tvec = origin - self.v0
        b1 = np.einsum("ij,ij->i", tvec, pvec) * inv
        qvec = np.cross(tvec, self.e1)
        b2 = (qvec @ u) * inv
        t = np.einsum("ij,ij->i", self.e2, qvec) * inv
        hit = facing & (b1 >= 0.0) & (b2 >= 0.0) & (b1 + b2 <= 1.0) & (t > tmin) & (t < tmax)
        if not hit.any():
            return None
        k = int(np.argmin(np.where(hit, t, math.inf)))  # of equal t, the first in the file
        return float(t[k]), k

    def normal(self, p: np.ndarray, index: int) -> np.ndarray:
        """The unit face normal of triangle ``index`` (flat: the same all over it)."""
        return self.normals[index]


def _place_mesh(mesh: Mesh, m: np.ndarray, material: Material) -> _Mesh:
    """Map a mesh's vertices by the affine part of ``m`` and keep its proper triangles."""
    obj = read_obj(mesh.path)
    corners = obj.vertices[obj.faces] @ m[:3, :3].T + m[:3, 3]  # (F, 3 corners, 3)
    v0 = corners[:, 0]
    e1, e2 = corners[:, 1] - v0, corners[:, 2] - v0
    cross = np.cross(e1, e2)
    twice_area = np.linalg.norm(cross, axis=1)
    # |e1 x e2| = |e1| |e2| sin(angle at v0): drop zero-area triangles and slivers.
    keep = twice_area > _FLAT * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    normals = cross[keep] / twice_area[keep, None]
    return _Mesh(v0[keep], e1[keep], e2[keep], normals, twice_area[keep], material)


# Placement of primitive kinds registered from outside the package (a plugin's test
# adds its own): definition type -> place(definition, world matrix, material) -> a
# surface with ``nearest`` and ``normal`` as _Ball's.
SURFACES: dict = {}


@dataclass
class _World:
    surfaces: list[_Ball | _Mesh]  # in placement order (it breaks ties)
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
                world.surfaces.append(_place_mesh(target, m, defs[target.material]))
            elif isinstance(target, Sphere):
                # Fold the radius into the map, so that intersection is with the unit sphere.
                m = m @ np.diag([target.radius, target.radius, target.radius, 1.0])
                inverse = np.linalg.inv(m[:3, :3])
                world.surfaces.append(_Ball(inverse, m[:3, 3].copy(), defs[target.material]))
            elif type(target) in SURFACES:
                world.surfaces.append(SURFACES[type(target)](target, m, defs[target.material]))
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
) -> tuple[float, _Ball | _Mesh, int] | None:
    """Return the nearest hit ``(t, surface, index)`` of the unit-direction ray, tmin < t < tmax.

    ``index`` is the triangle of a mesh (0 for a sphere).
    """
    tmin = _TMIN * max(1.0, float(np.linalg.norm(origin)))
    best: tuple[float, _Ball | _Mesh, int] | None = None
    for surface in world.surfaces:
        hit = surface.nearest(origin, u, tmin, tmax)
        if hit is not None and (best is None or hit[0] < best[0]):
            best = (hit[0], surface, hit[1])
    return best


def _radiance(world: _World, origin: np.ndarray, direction: np.ndarray, bounce: int, depth: int):
    """Colour seen along a ray (SPEC.md section 3), recursing for mirror bounces."""
    u = direction / np.linalg.norm(direction)
    hit = _nearest(world, origin, u)
    if hit is None:
        return np.zeros(3)
    t, surface, index = hit
    p = origin + t * u
    n = surface.normal(p, index)
    if n @ u > 0.0:
        n = -n  # the ray arrived from inside (a sphere) or the back (a triangle): face the ray
    spawn = p + n * _OFFSET * max(1.0, float(np.linalg.norm(p)))
    mat = surface.material
    c = np.array(mat.color, dtype=float)
    specular = mat.msm * c + (1.0 - mat.msm) * np.ones(3)
    colour = mat.ma * c * world.ambient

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
        highlight = max(-float(r @ u), 0.0) ** mat.msp
        colour = colour + mat.ml * c * intensity * nl + mat.ms * specular * intensity * highlight

    if mat.mr > 0.0 and bounce < depth:
        mirror = u - 2.0 * (u @ n) * n
        colour = colour + mat.mr * _radiance(world, spawn, mirror, bounce + 1, depth)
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
    scene: Scene,
    *,
    size: tuple[int, int] = (512, 512),
    spp: int = 4,
    depth: int = 3,
    shift: tuple[float, float] = (0.0, 0.0),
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
    shift : tuple of float
        ``(dx, dy)``: every sample moved right by dx and down by dy pixels (default none).
        A tiny shift tells the pixels where the image jumps (a sample on a silhouette or a
        mesh edge, where two tracers may rightly differ) from the ones where it is smooth.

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
    dx, dy = shift
    image = np.zeros((height, width, 3))
    for y in range(height):
        for x in range(width):
            total = np.zeros(3)
            for j in range(k):
                for i in range(k):
                    u = (x + (i + 0.5) / k + dx) / width
                    v = 1.0 - (y + (j + 0.5) / k + dy) / height
                    target = (1 - u) * ((1 - v) * ll + v * ul) + u * ((1 - v) * lr + v * ur)
                    total += _radiance(world, eye, target - eye, 0, depth)
            image[y, x] = total / (k * k)  # box filter: the plain mean
    return image
