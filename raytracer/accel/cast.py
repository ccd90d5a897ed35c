"""The public ray cast: nearest hits of any rays against a scene.

What the notebooks and the property tests use to look at the intersection math
directly, without rendering. Arrays are component-major, as everywhere in the
public API (and in :mod:`raytracer.integrator.shading`, so that what this returns can be
shaded as it is): a batch of vectors is ``(3, ...)``, for example ``(3, N)`` or
an image of rays ``(3, H, W)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from raytracer.accel.aggregate import Aggregate
from raytracer.core import vecmath
from raytracer.core.hits import NO_HIT, SurfaceHits
from raytracer.core.rays import Rays
from raytracer.world.model import World

__all__ = ["NO_HIT", "cast_rays"]


def cast_rays(
    world: World | Aggregate,
    origins: ArrayLike,
    directions: ArrayLike,
    *,
    t_max: ArrayLike = np.inf,
) -> SurfaceHits:
    """Trace rays against a world and report their nearest hits.

    Parameters
    ----------
    world : World or Aggregate
        What to trace against (an Aggregate is reused; a World is prepared first).
    origins : (3, ...) or (3,) array_like
        Ray origins; a single point is shared by every ray.
    directions : (3, ...) array_like
        Ray directions, normalised here; zero directions never hit.
    t_max : float or (...) array_like
        Ignore hits farther than this.

    Returns
    -------
    SurfaceHits
        With the rays' trailing shape ``(...)``: ``t`` (``inf`` for a miss),
        ``prim`` and ``material`` (``NO_HIT``, -1, for a miss), ``point``,
        ``normal`` and ``geometric`` ``(3, ...)`` (NaN for a miss; normals turned
        to face the ray, and ``outward`` says where that flipped them), ``view``
        (the unit directions).

    Examples
    --------
    >>> from raytracer.scene import parse_scene
    >>> from raytracer.world.model import flatten
    >>> w = flatten(parse_scene('''
    ...     (Material m (color 1 1 1) (ml 1))
    ...     (Sphere s (radius 2) (material m))
    ...     (Camera c)
    ...     (G g (I c1 c) (I s1 s (T 0 0 -10)))
    ...     (Render g)'''))
    >>> hit = cast_rays(w, [0, 0, 0], [[0, 0], [0, 1], [-1, 0]])  # two rays, as columns
    >>> hit.t.tolist(), hit.prim.tolist(), hit.normal[:, 0].tolist()
    ([8.0, inf], [0, -1], [0.0, 0.0, 1.0])
    """
    aggregate = world if isinstance(world, Aggregate) else Aggregate(world)
    dtype = aggregate.dtype
    d = np.asarray(directions, dtype=dtype)
    o = np.asarray(origins, dtype=dtype)
    if d.shape[:1] != (3,) or o.shape[:1] != (3,):
        raise ValueError("origins and directions must be (3, ...): x, y and z first")
    shape = d.shape[1:]
    d = d.reshape(3, -1)
    o = o.reshape(3, -1)
    if o.shape[1] not in (1, d.shape[1]):
        raise ValueError("origins must be one point or one point per direction")
    d, length = vecmath.safe_normalize(d)
    n = d.shape[1]
    t_max = np.broadcast_to(np.asarray(t_max, dtype=dtype), shape).reshape(n)
    rays = Rays(o, d, 0.0, np.where(length > 0, t_max, -np.inf))
    hits = aggregate.intersect_closest(rays)

    found = np.flatnonzero(hits.prim >= 0)
    out = {
        "t": hits.t,
        "prim": hits.prim,
        "material": np.full(n, NO_HIT, dtype=np.intp),
        "point": np.full((3, n), np.nan, dtype=dtype),
        "normal": np.full((3, n), np.nan, dtype=dtype),
        "geometric": np.full((3, n), np.nan, dtype=dtype),
        "outward": np.full(n, np.nan, dtype=dtype),
        "band": np.full(n, np.nan, dtype=dtype),
        "view": d,
    }
    if found.size:
        at = aggregate.surface(rays.take(found), hits.take(found))
        for name in ("material", "outward", "band"):
            out[name][found] = getattr(at, name)
        for name in ("point", "normal", "geometric"):
            out[name][:, found] = getattr(at, name)
    return SurfaceHits(
        **{
            name: value.reshape(((3,) if value.ndim == 2 else ()) + shape)
            for name, value in out.items()
        }
    )
