"""A deliberately simple, scalar reference implementation of SPEC.md sections 1-3, 5-8 and 10.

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
* Refraction (SPEC.md section 7): the transmitted ray starts on the far side,
  ``p - n * 1e-7 * max(1, |p|)``, a totally reflected one on the near side, like a mirror
  ray. A transparent shadow ray is followed from crossing to crossing: after each surface
  it crosses it starts again just past it (the same offset, to the far side), keeps its
  direction and counts hits up to the light as before. Two surfaces closer together along
  it than that offset (~1e-7 relative) may count as one.
* Area lights (SPEC.md section 8) are replaced, when the world is built, by their
  sqrt(N) x sqrt(N) sample points: ordinary point lights of colour/N, each with its own
  shadow ray. A light of side 0 or with N = 1 becomes the single point light at its
  centre with the whole colour, so that it equals a point light exactly (not only up to
  the rounding of N times colour/N). Jitter is not covered.
* Spot lights (SPEC.md section 10, the Berkeley dialect's type 2) are point lights at
  M(origin) whose colour at p is scaled by ``cos(theta)^x`` (``x`` the angularfalloff),
  cos theta the cosine between the unit axis M(0,0,-1)/|M(0,0,-1)| and (p - light)/dist,
  where it is positive, and 0 elsewhere; they shadow as point lights do. The primitives of
  section 9 are covered by their own modules (``tests/shapes/<kind>/reference.py``); a
  plug-in kind can register its own, see :data:`SURFACES`.
* A mesh written in the scene file (a student's ``(TRI ...)``, a ``Mesh`` with
  ``corners``) is placed like an OBJ's triangles, from its corners.
* Textures (docs/textures.md), for spheres and meshes only: the image is read with
  imageio (8-bit over 255, alpha dropped, grey to three channels) and looked up one hit
  at a time, bilinearly between the texel centres ``((i + 0.5) / W, 1 - (j + 0.5) / H)``
  (row j from the top), wrapping in both directions. A sphere's ``(u, v)`` is
  ``(0.5 + atan2(x, z) / 2 pi, 0.5 + asin(y) / pi)`` of the unit direction to the hit in
  its own frame; a triangle's is its corners' ``vt`` weighted by the hit's barycentrics,
  found as ratios of cross products. A corner without ``vt``, and any other kind, takes
  the image's mean colour. A ``MatMesh`` group is placed as one mesh per material of its
  faces (ties between equal distances then go to the material first in the palette).
* No jitter: samples sit on the regular k x k grid of SPEC.md section 2.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass

import numpy as np

from raytracer.scene.model import (
    Camera,
    Group,
    Light,
    Material,
    Mesh,
    Scene,
    Sphere,
    Transform,
)
from raytracer.scene.obj import read_obj

__all__ = [
    "AREA_SIDE",
    "SURFACES",
    "area_light_points",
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
    uv: np.ndarray | None = None  # (F, 3 corners, 2) vt coordinates, NaN where absent

    def texcoord(self, p: np.ndarray, index: int) -> tuple[float, float] | None:
        """The corners' ``vt`` weighted by the barycentrics of ``p`` on triangle ``index``."""
        if self.uv is None:
            return None
        # p - v0 = b1 e1 + b2 e2; crossing with e2 (or e1) leaves one term along the normal.
        w = p - self.v0[index]
        n, area = self.normals[index], float(self.twice_area[index])
        b1 = float(np.cross(w, self.e2[index]) @ n) / area
        b2 = float(np.cross(self.e1[index], w) @ n) / area
        uv = (1.0 - b1 - b2) * self.uv[index, 0] + b1 * self.uv[index, 1] + b2 * self.uv[index, 2]
        if not np.isfinite(uv).all():
            return None
        return float(uv[0]), float(uv[1])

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


def _place_mesh(mesh: Mesh, m: np.ndarray, material: Material, obj=None, faces=None) -> _Mesh:
    """Map a mesh's vertices by the affine part of ``m`` and keep its proper triangles.

    ``obj`` is the mesh as read (default: read here), ``faces`` which of its triangles to
    place (default: all).
    """
    written = getattr(mesh, "corners", None)
    uv = None
    if written is not None:  # (TRI ...): the triangles' corners, in the file
        triangles = np.array(written, dtype=float).reshape(-1, 3, 3)
    else:
        if obj is None:
            obj = read_obj(mesh.path, texcoords=getattr(material, "texture", None) is not None)
        index = obj.faces if faces is None else obj.faces[faces]
        triangles = obj.vertices[index]
        if getattr(obj, "texcoords", None) is not None:
            corner = obj.face_texcoords if faces is None else obj.face_texcoords[faces]
            table = np.vstack([obj.texcoords, [[math.nan, math.nan]]])  # -1: the NaN row
            uv = table[corner]
    corners = triangles @ m[:3, :3].T + m[:3, 3]  # (F, 3 corners, 3)
    v0 = corners[:, 0]
    e1, e2 = corners[:, 1] - v0, corners[:, 2] - v0
    cross = np.cross(e1, e2)
    twice_area = np.linalg.norm(cross, axis=1)
    # |e1 x e2| = |e1| |e2| sin(angle at v0): drop zero-area triangles and slivers.
    keep = twice_area > _FLAT * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    normals = cross[keep] / twice_area[keep, None]
    return _Mesh(
        v0[keep],
        e1[keep],
        e2[keep],
        normals,
        twice_area[keep],
        material,
        None if uv is None else uv[keep],
    )


def _place_meshes(mesh: Mesh, m: np.ndarray, defs) -> list[_Mesh]:
    """A mesh's placed triangles: one :class:`_Mesh`, or one per material of a MatMesh group."""
    palette = getattr(mesh, "palette", ())
    if not palette:
        return [_place_mesh(mesh, m, defs[mesh.material])]
    obj = mesh.source  # the group's triangles, as the scene read them
    return [
        _place_mesh(mesh, m, defs[palette[k]], obj, np.flatnonzero(obj.face_material == k))
        for k in range(len(palette))
        if (obj.face_material == k).any()
    ]


_IMAGES: dict = {}


def _image(path) -> np.ndarray:
    """A texture file as ``(H, W, 3)`` float64 in [0, 1], read once per path."""
    key = str(path)
    if key not in _IMAGES:
        import imageio.v3 as iio

        data = np.asarray(iio.imread(path))
        if data.ndim == 2:
            data = data[:, :, None]
        data = np.repeat(data[:, :, :1], 3, axis=2) if data.shape[2] < 3 else data[:, :, :3]
        scale = float(np.iinfo(data.dtype).max) if data.dtype.kind in "ui" else 1.0
        _IMAGES[key] = data.astype(float) / scale
    return _IMAGES[key]


def _texel(image: np.ndarray, u: float, v: float) -> np.ndarray:
    """Bilinear lookup at ``(u, v)``, one hit: the four texel centres round it, wrapped."""
    height, width = image.shape[:2]
    x = u * width - 0.5  # column, counting texel centres from 0
    y = (1.0 - v) * height - 0.5  # row from the top: v = 1 is row 0
    i, j = math.floor(x), math.floor(y)
    fx, fy = x - i, y - j
    total = np.zeros(3)
    weights = {(0, 0): (1 - fx) * (1 - fy), (1, 0): fx * (1 - fy)}
    weights.update({(0, 1): (1 - fx) * fy, (1, 1): fx * fy})
    for (di, dj), weight in weights.items():
        total += weight * image[(j + dj) % height, (i + di) % width]
    return total


def _object_colour(surface, p: np.ndarray, index: int) -> np.ndarray:
    """The colour C at a hit: the material's, or its texture's (SPEC.md section 3's C)."""
    mat = surface.material
    path = getattr(mat, "texture", None)
    if path is None:
        return np.array(mat.color, dtype=float)
    image = _image(path)
    uv = None
    if isinstance(surface, _Ball):
        # The unit sphere's frame: u from atan2 about +y (u = 1/2 towards +z), v from latitude.
        q = surface.inverse @ (p - surface.offset)
        x, y, z = q / np.linalg.norm(q)
        latitude = math.asin(max(-1.0, min(1.0, y)))
        uv = (0.5 + math.atan2(x, z) / (2 * math.pi), 0.5 + latitude / math.pi)
    elif isinstance(surface, _Mesh):
        uv = surface.texcoord(p, index)
    if uv is None:
        return image.reshape(-1, 3).mean(axis=0)
    return _texel(image, *uv)


# Placement of primitive kinds registered from outside the package (a plugin's test
# adds its own): definition type -> place(definition, world matrix, material) -> a
# surface with ``nearest`` and ``normal`` as _Ball's.
SURFACES: dict = {}

# Light kinds registered from outside the package (a plugin's test adds its own), by
# kind name -> place(light, world matrix) -> the point lights it stands for, each
# (position (3,), colour (3,), falloff, deaddistance).
LIGHTS: dict = {}

# The kinds of SPEC.md section 9, each re-derived in a module of its own
# (tests/shapes/<kind>/reference.py) that maps its definition type to its place function.
KIND_MODULES = ("cylinder", "cone", "lens", "quadric", "torus", "superquadric")
for _kind in KIND_MODULES:
    SURFACES.update(importlib.import_module(f"tests.shapes.{_kind}.reference").SURFACES)


@dataclass
class _World:
    surfaces: list[_Ball | _Mesh]  # in placement order (it breaks ties)
    # Point lights, area-light samples among them: position, colour, falloff, deaddistance.
    points: list[tuple[np.ndarray, np.ndarray, float, float]]
    directionals: list[tuple[np.ndarray, np.ndarray]]  # travel direction (unit), colour
    ambient: np.ndarray
    # Spot lights: position, unit axis, colour, falloff, deaddistance, angularfalloff.
    spots: list[tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]]
    transmission: bool = True  # False: mt is ignored, every surface is opaque (the course)
    tint_glass: bool = False  # SPEC.md section 7's tinted option: mt * C instead of mt
    camera: tuple[np.ndarray, ...] | None = None  # eye, LL, LR, UL, UR


AREA_SIDE = 0.3  # SPEC.md section 8: the side of an area light that gives none


def _is_area_light(light: Light, dialect: str) -> bool:
    """Whether a light is an area light (SPEC.md section 8: the Stanford type 3)."""
    return light.kind == "area"


def _grid_side(samples: int) -> int:
    """The g of a g x g grid of ``samples`` points; a ValueError unless it is a square."""
    g = math.isqrt(samples) if samples >= 1 else 0
    if g < 1 or g * g != samples:
        raise ValueError(f"light_samples must be a perfect square (1, 4, 9, ...), got {samples}")
    return g


def area_light_points(light: Light, m: np.ndarray, samples: int) -> list[np.ndarray]:
    """Return the world positions of an area light's sample points (SPEC.md section 8).

    The cell centres of a g x g grid (g = sqrt(samples)) on the square of side ``size``
    in the light's local x-z plane, centred at its origin, mapped by ``m``; the order is
    ``(a, b)`` row-major, ``a`` along local x. A side of 0 or one sample: the centre alone.
    """
    g = _grid_side(samples)
    side = float(light.param("size", AREA_SIDE))
    if side == 0.0 or samples == 1:
        return [_apply(m, np.zeros(3))]
    cells = [((a + 0.5) / g - 0.5) * side for a in range(g)]
    return [_apply(m, np.array([x, 0.0, z])) for x in cells for z in cells]


def _build_world(
    scene: Scene, transmission: bool = True, light_samples: int = 16, tint_glass: bool = False
) -> _World:
    """Walk the Render group depth-first in file order, placing everything it holds."""
    _grid_side(light_samples)
    world = _World([], [], [], np.zeros(3), [], transmission, tint_glass)
    defs = scene.definitions

    def walk(group: Group, parent: np.ndarray) -> None:
        for inst in group.instances:
            m = parent @ instance_matrix(inst.transforms)  # nested groups: parent x child
            target = defs[inst.target]
            if isinstance(target, Group):
                walk(target, m)
            elif isinstance(target, Mesh):
                world.surfaces.extend(_place_meshes(target, m, defs))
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
        if _is_area_light(light, scene.dialect):
            # Each sample point is a point light of colour/N (SPEC.md section 8).
            points = area_light_points(light, m, light_samples)
            for position in points:
                world.points.append(
                    (position, color / len(points), light.falloff, light.deaddistance)
                )
        elif light.kind in LIGHTS:
            world.points.extend(LIGHTS[light.kind](light, m))
        elif light.kind == "ambient":
            world.ambient = world.ambient + color
        elif light.kind == "point":
            world.points.append((_apply(m, np.zeros(3)), color, light.falloff, light.deaddistance))
        elif light.kind == "directional":
            direction = m[:3, :3] @ np.array([0.0, 0.0, -1.0])  # a vector: w = 0, no translation
            world.directionals.append((direction / np.linalg.norm(direction), color))
        elif light.kind == "spot":
            # SPEC.md section 10: at M(origin), aimed along M(0, 0, -1), normalised.
            axis = m[:3, :3] @ np.array([0.0, 0.0, -1.0])
            exponent = float(light.param("angularfalloff", 0.0))
            world.spots.append(
                (
                    _apply(m, np.zeros(3)),
                    axis / np.linalg.norm(axis),
                    color,
                    light.falloff,
                    light.deaddistance,
                    exponent,
                )
            )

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


def _lift(p: np.ndarray) -> float:
    """How far a spawned ray starts from the surface point ``p``."""
    return _OFFSET * max(1.0, float(np.linalg.norm(p)))


def _light_share(world: _World, start: np.ndarray, to_light: np.ndarray, target):
    """Return the share of a light that reaches ``start`` along the unit ``to_light``.

    ``target`` is the light's position (None: a directional light, at infinity). 1 is
    unshadowed, 0 in full shadow. Without transmission any surface on the way blocks the
    light; with it, the shadow ray is not bent, each surface it crosses passes ``mt`` of
    what reaches it, and an opaque one (``mt = 0``) blocks it (SPEC.md sections 3, 7).
    With tinted glass a crossing passes ``mt * C`` (C the colour there), and the share is
    an array of shape (3,) per channel; else a float.
    """
    share, origin = 1.0, start
    while True:
        if target is None:
            hit = _nearest(world, origin, to_light)
        else:
            reach = float(to_light @ (target - origin))  # what is left of the way
            hit = _nearest(world, origin, to_light, (1.0 - 1e-9) * reach)
        if hit is None:
            return share
        t, surface, index = hit
        mt = surface.material.mt
        if not (world.transmission and mt > 0.0):
            return 0.0
        # Go on from just past the crossing: off the surface, on its far side.
        p = origin + t * to_light
        share = share * (mt * _object_colour(surface, p, index) if world.tint_glass else mt)
        n = surface.normal(p, index)
        if n @ to_light < 0.0:
            n = -n  # the side the shadow ray leaves to
        origin = p + n * _lift(p)


def _refracted(u: np.ndarray, n: np.ndarray, eta: float) -> np.ndarray | None:
    """Snell's law: the transmitted direction of unit ``u`` through the normal ``n``.

    ``n`` is unit and faces the ray (``u . n <= 0``); ``eta`` is the index of refraction
    on the ray's side over that on the far side. None for total internal reflection.
    """
    c1 = -float(u @ n)
    k = 1.0 - eta * eta * (1.0 - c1 * c1)
    if k < 0.0:
        return None
    return eta * u + (eta * c1 - math.sqrt(k)) * n


def _radiance(world: _World, origin: np.ndarray, direction: np.ndarray, bounce: int, depth: int):
    """Colour seen along a ray (SPEC.md sections 3 and 7), recursing for secondary rays."""
    u = direction / np.linalg.norm(direction)
    hit = _nearest(world, origin, u)
    if hit is None:
        return np.zeros(3)
    t, surface, index = hit
    p = origin + t * u
    outward = surface.normal(p, index)  # spheres: out of the solid; triangles: by winding
    entering = float(outward @ u) < 0.0
    n = outward
    if n @ u > 0.0:
        n = -n  # the ray arrived from inside (a sphere) or the back (a triangle): face the ray
    near = p + n * _lift(p)  # where shadow and mirror rays start: the ray's side
    mat = surface.material
    c = _object_colour(surface, p, index)
    specular = mat.msm * c + (1.0 - mat.msm) * np.ones(3)
    colour = mat.ma * c * world.ambient

    # Each light as (l, I, shadow target): l towards the light, target None = at infinity.
    lights = [(-direc, col, None) for direc, col in world.directionals]
    for pos, col, falloff, dead in world.points:
        dist = float(np.linalg.norm(pos - p))
        if dist > 0.0:  # a light exactly on the surface has no direction
            lights.append(((pos - p) / dist, col / (dist + dead) ** falloff, pos))
    for pos, axis, col, falloff, dead, exponent in world.spots:
        dist = float(np.linalg.norm(pos - p))
        if dist == 0.0:
            continue
        cos_theta = float(axis @ (p - pos)) / dist  # off the axis, seen from the light
        if cos_theta <= 0.0:
            continue  # behind the light: nothing
        cone = min(cos_theta, 1.0) ** exponent  # Python's 0.5 ** 0.0 is 1.0: x = 0 is flat
        lights.append(((pos - p) / dist, cone * col / (dist + dead) ** falloff, pos))
    for to_light, intensity, target in lights:
        nl = float(n @ to_light)
        if nl <= 0.0:
            continue
        if target is None:
            share = _light_share(world, near, to_light, None)
        else:
            reach = float(np.linalg.norm(target - near))
            share = _light_share(world, near, (target - near) / reach, target)
        if not np.any(share):
            continue
        intensity = share * intensity
        r = -to_light + 2.0 * nl * n
        # Python's 0.0 ** 0.0 is 1.0, which is the contract's x^0 = 1.
        highlight = max(-float(r @ u), 0.0) ** mat.msp
        colour = colour + mat.ml * c * intensity * nl + mat.ms * specular * intensity * highlight

    if bounce >= depth:
        return colour
    mirror = u - 2.0 * (u @ n) * n
    if mat.mr > 0.0:
        colour = colour + mat.mr * _radiance(world, near, mirror, bounce + 1, depth)
    if world.transmission and mat.mt > 0.0:
        # Snell's law (SPEC.md section 7): mtn <= 0 reads as 1; outside is air.
        index_of_refraction = mat.mtn if mat.mtn > 0.0 else 1.0
        eta = 1.0 / index_of_refraction if entering else index_of_refraction
        through = _refracted(u, n, eta)
        if through is None:  # total internal reflection: the share goes to the mirror ray
            seen = _radiance(world, near, mirror, bounce + 1, depth)
        else:
            far = p - n * _lift(p)  # the far side of the surface
            seen = _radiance(world, far, through, bounce + 1, depth)
        colour = colour + mat.mt * (c * seen if world.tint_glass else seen)
    return colour


def trace_reference(
    scene: Scene,
    origin,
    direction,
    depth: int = 3,
    *,
    transmission: bool = True,
    light_samples: int = 16,
    tint_glass: bool = False,
) -> np.ndarray:
    """Return the colour seen along one primary ray (bounce count 0).

    Parameters
    ----------
    scene : Scene
        A parsed scene; its Render group is placed.
    origin, direction : array_like
        The ray, world coordinates; the direction need not be unit length.
    depth : int
        The bounce limit for mirror and transmitted rays (0: no bounces).
    transmission : bool
        Transparent materials as SPEC.md section 7 says (default); False renders every
        surface opaque, with opaque shadows, as the course's reference images did.
    light_samples : int
        Sample points N of each area light, a perfect square (SPEC.md section 8).
    tint_glass : bool
        SPEC.md section 7's tinted glass: ``mt * C`` per channel for the transmitted
        term and at every crossing of a shadow ray (default: ``mt`` alone).

    Returns
    -------
    numpy.ndarray
        Shape (3,), float64, unclipped.
    """
    world = _build_world(scene, transmission, light_samples, tint_glass)
    return _radiance(world, np.asarray(origin, float), np.asarray(direction, float), 0, depth)


def render_reference(
    scene: Scene,
    *,
    size: tuple[int, int] = (512, 512),
    spp: int = 4,
    depth: int = 3,
    shift: tuple[float, float] = (0.0, 0.0),
    transmission: bool = True,
    light_samples: int = 16,
    tint_glass: bool = False,
    pixels=None,
) -> np.ndarray:
    """Render a scene per SPEC.md sections 2-3 and 6-8, one sample at a time.

    Parameters
    ----------
    scene : Scene
        A parsed scene.
    size : tuple of int
        ``(W, H)`` in pixels.
    spp : int
        Samples per pixel, a perfect square k*k (SPEC.md counts k per pixel edge).
    depth : int
        The bounce limit for mirror and transmitted rays.
    shift : tuple of float
        ``(dx, dy)``: every sample moved right by dx and down by dy pixels (default none).
        A tiny shift tells the pixels where the image jumps (a sample on a silhouette or a
        mesh edge, where two tracers may rightly differ) from the ones where it is smooth.
    transmission : bool
        Transparent materials as SPEC.md section 7 says (default); False renders every
        surface opaque, with opaque shadows, as the course's reference images did.
    light_samples : int
        Sample points N of each area light, a perfect square (SPEC.md section 8).
    tint_glass : bool
        SPEC.md section 7's tinted glass: ``mt * C`` per channel for the transmitted
        term and at every crossing of a shadow ray (default: ``mt`` alone).
    pixels : sequence of (int, int), optional
        Render only these pixels ``(x, y)`` (column, row from the top) of the W x H image:
        the result is then of shape (len(pixels), 3), in the order given.

    Returns
    -------
    numpy.ndarray
        Shape (H, W, 3), float64, unclipped, row 0 at the top; (P, 3) with ``pixels``.
    """
    k = math.isqrt(spp)
    if k < 1 or k * k != spp:
        raise ValueError(f"spp must be a perfect square (k*k samples), got {spp}")
    width, height = size
    world = _build_world(scene, transmission, light_samples, tint_glass)
    if world.camera is None:
        raise ValueError("the rendered group holds no camera")
    eye, ll, lr, ul, ur = world.camera
    dx, dy = shift

    def pixel(x: int, y: int) -> np.ndarray:
        total = np.zeros(3)
        for j in range(k):
            for i in range(k):
                u = (x + (i + 0.5) / k + dx) / width
                v = 1.0 - (y + (j + 0.5) / k + dy) / height
                target = (1 - u) * ((1 - v) * ll + v * ul) + u * ((1 - v) * lr + v * ur)
                total += _radiance(world, eye, target - eye, 0, depth)
        return total / (k * k)  # box filter: the plain mean

    if pixels is not None:
        return np.array([pixel(x, y) for x, y in pixels]).reshape(-1, 3)
    image = np.zeros((height, width, 3))
    for y in range(height):
        for x in range(width):
            image[y, x] = pixel(x, y)
    return image
