"""Evidence: the textbook ray-sphere test and fixed epsilons against this implementation.

Run ``python -m benchmarks.evidence`` from the repository root (``--rays N`` for a
smaller or larger sample; it needs mpmath, from the ``test`` extra). It prints one
markdown table per precision (float64, then float32) for the main hard cases of
``docs/robustness.md``, each measured on the same fixed-seed sample of rays for every
method:

======================  ==============================================================
HC1 small/far sphere    camera rays at a sphere of radius r from distance D, half of
                        them aimed inside the silhouette, half outside
HC2 grazing             rays at impact parameters ``r (1 +- delta)``,
                        ``delta = 10**U(-12, -2)``, from D = 1e4 r
HC3 self-intersection   rays spawned from hit points into the outer hemisphere; any hit
                        on the sphere they leave is a self-hit (shadow acne)
HC6 thin shell          the same rays inside a concentric shell ``r (1 + 1e-5)``: each
                        one must hit the shell; a miss is a light leak
HC9 extreme ellipsoid   the unit sphere scaled by (1e-4, 1, 1e4), origins in
                        ``[-2e4, 2e4]^3`` aimed at interior points: every ray must hit
======================  ==============================================================

Methods (columns):

* **textbook**: ``t = (-b -+ sqrt(b^2 - 4ac)) / 2a`` with ``f = o - c``; hit point
  ``o + t d``; spawned rays start at the hit point with ``t_min = 0``;
* **t_min = 1e-4**: the textbook solver; spawned rays ignore hits closer than 1e-4;
* **+1e-4 n**: the textbook solver; spawned rays start ``1e-4`` along the normal;
* **this**: :func:`raytracer.shapes.spheres.intersect` and ``surface`` (Hearn-Baker
  discriminant, Press roots, re-projected point, error band), spawned rays from
  :func:`raytracer.core.hits.offset_origin` (the offset of ``SurfaceHits.spawn``) with
  ``t_min = band``, as the integrator makes them; :mod:`raytracer.shapes.ellipsoids`
  for HC9.

The three baselines are implemented here, in a few lines each (``_textbook``,
``_spawn_baseline``); the last column calls the project's own functions.

How to read the cells: *misclassified* is the share of rays whose hit or miss disagrees
with exact arithmetic (mpmath on the exact float inputs); *rays in the B1 band* says how
many of them lie within ``4u(|f| + r)`` of tangency, where docs/robustness.md's bar B1 makes
no promise (in float32 at D = 1e4 that is every ray: float32 cannot place a 1e-3 sphere
there at all); *max rel. t error* is over non-grazing hits (impact <= 0.9 r; for the
ellipsoid, world-space incidence ``|n.d| >= 0.2``, since a ray can meet its 1e-4-thin
side at a glancing angle whatever its object-space impact), in units of the unit
roundoff u (2^-53 or 2^-24); *self-hits* and *leaks* are shares of spawned
rays. The bar asks 0 of every share for this implementation in float64, and in float32
where the coordinates are small enough for it (B10: the float32 rows at |c| = 100 and
1e4 and the HC9 ellipsoid are outside that, and the renderer warns about such scenes).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mpmath as mp
import numpy as np
from numpy.typing import NDArray

from raytracer.core.hits import offset_origin
from raytracer.shapes import ellipsoids, spheres

METHODS = ("textbook", "t_min = 1e-4", "+1e-4 n", "this")
FIXED_EPSILON = 1e-4
SHELL_GAP = 1e-5


@dataclass
class Row:
    """One line of the table: a case, what is measured, and a value per method."""

    case: str
    metric: str
    values: dict[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------------------
# The baselines, as a textbook or a student solution writes them


def _textbook(c: NDArray, r, o: NDArray, d: NDArray, t_min) -> NDArray:
    """Nearest root above ``t_min`` of the quadratic formula; ``inf`` for a miss."""
    f = o - c
    a = np.sum(d * d, axis=0)
    b = 2 * np.sum(f * d, axis=0)
    cc = np.sum(f * f, axis=0) - r * r
    disc = b * b - 4 * a * cc
    root = np.sqrt(np.where(disc >= 0, disc, 0))
    t0, t1 = (-b - root) / (2 * a), (-b + root) / (2 * a)
    t = np.where(t0 > t_min, t0, np.where(t1 > t_min, t1, np.inf))
    return np.where(disc >= 0, t, np.inf)


def _spawn_baseline(method: str, p: NDArray, n: NDArray) -> tuple[NDArray, NDArray | float]:
    """Origin and ``t_min`` of a spawned ray for one of the fixed-epsilon baselines."""
    if method == "t_min = 1e-4":
        return p, p.dtype.type(FIXED_EPSILON)
    if method == "+1e-4 n":
        return p + p.dtype.type(FIXED_EPSILON) * n, p.dtype.type(0)
    return p, p.dtype.type(0)


# --------------------------------------------------------------------------------------
# Exact reference


def _exact(f, d, radius) -> tuple[list, float]:
    """Exact positive roots (ascending) and impact parameter / radius, mpmath."""
    a = sum(x * x for x in d)
    b = sum(x * y for x, y in zip(f, d, strict=True))
    ff = sum(x * x for x in f)
    disc = b * b - a * (ff - radius * radius)
    impact = mp.sqrt(max(ff - b * b / a, mp.mpf(0)))
    roots = []
    if disc >= 0:
        s = mp.sqrt(disc)
        roots = [t for t in ((-b - s) / a, (-b + s) / a) if t > 0]
    return roots, impact


def exact_sphere(c, r, o, d):
    """Exact nearest positive root (None: a miss), impact parameter and ``|o - c|``."""
    with mp.workdps(60):
        cm, om, dm = ([mp.mpf(float(x)) for x in v] for v in (c, o, d))
        f = [x - y for x, y in zip(om, cm, strict=True)]
        roots, impact = _exact(f, dm, mp.mpf(float(r)))
        return (roots[0] if roots else None), impact, mp.sqrt(sum(x * x for x in f))


def exact_ellipsoid(object_from_world, o, d):
    """Exact nearest positive root of ``|A (o + t d) + a| = 1`` (None: a miss).

    Returns ``(t, incidence)``, the second the world-space ``|n.d| / |d|`` at the exact hit
    (how far from grazing the ray meets the surface).
    """
    with mp.workdps(60):
        m = [[mp.mpf(float(x)) for x in row] for row in object_from_world]
        om, dm = [mp.mpf(float(x)) for x in o], [mp.mpf(float(x)) for x in d]
        fo = [sum(m[i][j] * om[j] for j in range(3)) + m[i][3] for i in range(3)]
        do = [sum(m[i][j] * dm[j] for j in range(3)) for i in range(3)]
        roots, _ = _exact(fo, do, mp.mpf(1))
        if not roots:
            return None, 0.0
        q = [fo[i] + roots[0] * do[i] for i in range(3)]  # the hit, in object space
        normal = [sum(m[i][k] * q[i] for i in range(3)) for k in range(3)]  # A^T q
        cos = abs(sum(x * y for x, y in zip(normal, dm, strict=True)))
        cos /= mp.sqrt(sum(x * x for x in normal) * sum(x * x for x in dm))
        return roots[0], float(cos)


# --------------------------------------------------------------------------------------
# Samples


def _unit(v: NDArray) -> NDArray:
    return v / np.linalg.norm(v, axis=0)


def camera_rays(rng, c, r, distance, impacts, dtype):
    """Rays from ``distance`` away at impact parameters ``impacts`` (in radii)."""
    n = len(impacts)
    w = _unit(rng.normal(size=(3, n)))
    side = _unit(np.cross(w, rng.normal(size=(3, n)), axis=0))
    o = c[:, None] + distance * w
    d = _unit(c[:, None] + r * impacts * side - o)
    return o.astype(dtype), d.astype(dtype)


def hemisphere(rng, n: NDArray) -> NDArray:
    """One uniform direction per column of unit normals ``n``, on their side."""
    w = _unit(rng.normal(size=n.shape))
    cos = np.sum(w * n, axis=0)
    return np.where(cos < 0, w - 2 * cos * n, w).astype(n.dtype)


# --------------------------------------------------------------------------------------
# Measurements


def classification(c, r, o, d, u, solvers) -> tuple[dict, dict, float]:
    """Misclassified shares and max relative t error (in u) of each solver on rays o, d.

    Returns ``(wrong, worst, in_band)``: ``wrong[name]`` is the share of rays (%) whose
    hit or miss disagrees with exact arithmetic, ``worst[name]`` the largest relative t
    error over non-grazing hits (impact <= 0.9 r), ``in_band`` the share of rays inside
    B1's band ``4u(|f| + r)`` around tangency, where no floating-point method is
    promised to be right (the misclassified share counts them too).
    """
    results = {name: solve(o, d) for name, solve in solvers.items()}
    wrong = dict.fromkeys(solvers, 0)
    worst = dict.fromkeys(solvers, 0.0)
    in_band = 0
    for j in range(d.shape[1]):
        t_star, impact, f_norm = exact_sphere(c, r, o[:, j], d[:, j])
        in_band += abs(impact - float(r)) <= 4 * u * (f_norm + float(r))
        for name, t in results.items():
            if (t_star is None) != (not math.isfinite(t[j])):
                wrong[name] += 1
            elif t_star is not None and impact <= 0.9 * float(r):
                error = abs(mp.mpf(float(t[j])) - t_star) / t_star / u
                worst[name] = max(worst[name], float(error))
    n = d.shape[1]
    return {k: 100 * v / n for k, v in wrong.items()}, worst, 100 * in_band / n


def sphere_hits_both_ways(c, r, o, d):
    """Hit points and normals by the textbook (raw point) and by this implementation."""
    dtype = o.dtype
    t_naive = _textbook(c[:, None], r, o, d, dtype.type(0))
    t_this = spheres.intersect(c[:, None], np.array([r], dtype), o, d, dtype.type(0), np.inf)
    keep = np.isfinite(t_naive) & np.isfinite(t_this)
    o, d, t_naive, t_this = o[:, keep], d[:, keep], t_naive[keep], t_this[keep]
    p = o + t_naive * d
    naive = (p, (p - c[:, None]) / r)
    m = int(keep.sum())
    this = spheres.surface(np.broadcast_to(c[:, None], (3, m)), np.full(m, r, dtype), o, d, t_this)
    return naive, this


def spawned(rng, c, r, o, d, target: Callable) -> dict:
    """Share of spawned rays (one per hit, outer hemisphere) for which ``target`` is True.

    ``target(method, origin, w, t_min)`` gets each method's spawned rays.
    """
    (p, n), this = sphere_hits_both_ways(c, r, o, d)
    out = {}
    for method in METHODS[:3]:
        w = hemisphere(rng, n)
        origin, t_min = _spawn_baseline(method, p, n)
        out[method] = 100 * float(np.mean(target(method, origin, w, t_min)))
    w = hemisphere(rng, this.normal)
    origin = offset_origin(this.point, this.normal, this.band, w)
    out["this"] = 100 * float(np.mean(target("this", origin, w, this.band)))
    return out


def self_hit_row(rng, label, c, r, n_rays, dtype) -> Row:
    """HC3: spawned rays that hit the sphere they leave, per method."""
    c = np.asarray(c, dtype=np.float64)
    o, d = camera_rays(rng, c, r, 10 * r, 0.95 * rng.random(n_rays), dtype)
    c_, r_ = c.astype(dtype), dtype(r)

    def hits_itself(method, origin, w, t_min):
        if method == "this":
            return np.isfinite(
                spheres.intersect(c_[:, None], np.array([r_]), origin, w, t_min, np.inf)
            )
        return np.isfinite(_textbook(c_[:, None], r_, origin, w, t_min))

    return Row(label, "self-hits %", spawned(rng, c_, r_, o, d, hits_itself))


def leak_row(rng, label, c, r, n_rays, dtype) -> Row:
    """HC6: spawned rays from the inner sphere that miss a shell at ``r (1 + 1e-5)``."""
    c = np.asarray(c, dtype=np.float64)
    outer = r * (1 + SHELL_GAP)
    # Start the primary rays between the two spheres, so that they meet the inner one.
    start = c[:, None] + r * (1 + SHELL_GAP / 2) * _unit(rng.normal(size=(3, n_rays)))
    aim = c[:, None] + 0.95 * r * _unit(rng.normal(size=(3, n_rays)))
    o, d = start.astype(dtype), _unit(aim - start).astype(dtype)
    c_, r_, outer_ = c.astype(dtype), dtype(r), dtype(outer)

    def misses_shell(method, origin, w, t_min):
        if method == "this":
            t = spheres.intersect(c_[:, None], np.array([outer_]), origin, w, t_min, np.inf)
        else:
            t = _textbook(c_[:, None], outer_, origin, w, t_min)
        return ~np.isfinite(t)

    return Row(label, "leaks %", spawned(rng, c_, r_, o, d, misses_shell))


def camera_rows(rng, label, r, distance, n_rays, dtype, *, grazing=False) -> list[Row]:
    """HC1/HC2: misclassified rays and t accuracy of camera rays, per method."""
    c = np.array([0.0, 0.0, 0.0])
    half = n_rays // 2
    if grazing:
        delta = 10.0 ** rng.uniform(-12, -2, n_rays)
        impacts = 1 + np.where(np.arange(n_rays) < half, -delta, delta)
    else:
        impacts = np.concatenate([rng.uniform(0, 0.999, half), rng.uniform(1.02, 2, n_rays - half)])
    o, d = camera_rays(rng, c, r, distance, impacts, dtype)
    c_, r_ = c.astype(dtype), dtype(r)
    naive = lambda o, d: _textbook(c_[:, None], r_, o, d, dtype(0))  # noqa: E731

    def this(o, d):
        return spheres.intersect(c_[:, None], np.array([r_]), o, d, dtype(0), np.inf)

    u = float(np.finfo(dtype).eps) / 2
    wrong, worst, in_band = classification(c_, r_, o, d, u, {"textbook": naive, "this": this})
    same = lambda v: {m: v["this" if m == "this" else "textbook"] for m in METHODS}  # noqa: E731
    rows = [
        Row(label, "misclassified %", same(wrong)),
        Row(label, "rays in the B1 band %", dict.fromkeys(METHODS, in_band)),
    ]
    if not grazing:
        rows.append(Row(label, "max rel. t error / u", same(worst)))
    return rows


def ellipsoid_rows(rng, n_rays, dtype) -> list[Row]:
    """HC9: S(1e-4, 1, 1e4) at (5, 5, 5): missed rays (all should hit) and t accuracy."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    linear = q * np.array([1e-4, 1.0, 1e4])
    centre = np.full(3, 5.0)
    inv = np.linalg.inv(linear)
    object_from_world = np.concatenate([inv, (-inv @ centre)[:, None]], axis=1).astype(dtype)
    o = rng.uniform(-2e4, 2e4, (3, n_rays))
    inner = _unit(rng.normal(size=(3, n_rays))) * 0.9 * rng.random(n_rays) ** (1 / 3)
    d = _unit(linear @ inner + centre[:, None] - o)
    o, d = o.astype(dtype), d.astype(dtype)
    # The textbook formula in the ellipsoid's frame (what a student's code does).
    a_lin, a_off = object_from_world[:, :3], object_from_world[:, 3:]
    t_naive = _textbook(np.zeros((3, 1), dtype), dtype(1), a_lin @ o + a_off, a_lin @ d, dtype(0))
    t_this = ellipsoids.intersect(object_from_world[None], o, d, dtype(0), np.inf)
    u = float(np.finfo(dtype).eps) / 2
    worst = {"textbook": 0.0, "this": 0.0}
    for j in range(min(n_rays, 400)):  # the oracle is the slow part
        t_star, incidence = exact_ellipsoid(object_from_world, o[:, j], d[:, j])
        if incidence < 0.2:
            continue  # grazing in world space (see the module docstring)
        for name, t in (("textbook", t_naive), ("this", t_this)):
            if t_star is not None and math.isfinite(t[j]):
                error = float(abs(mp.mpf(float(t[j])) - t_star) / t_star / u)
                worst[name] = max(worst[name], error)
    missed = {
        "textbook": 100 * np.mean(~np.isfinite(t_naive)),
        "this": 100 * np.mean(~np.isfinite(t_this)),
    }
    same = lambda v: {m: float(v["this" if m == "this" else "textbook"]) for m in METHODS}  # noqa: E731
    label = "HC9 ellipsoid S(1e-4, 1, 1e4)"
    return [Row(label, "missed %", same(missed)), Row(label, "max rel. t error / u", same(worst))]


def measure(dtype, n_rays: int = 2000, seed: int = 2024) -> list[Row]:
    """Every row of the table for one precision."""
    rng = np.random.default_rng(seed)
    rows = []
    rows += camera_rows(rng, "HC1 r = 1e-3, D = 1e4", 1e-3, 1e4, n_rays, dtype)
    rows += camera_rows(rng, "HC1 r = 0.1, D = 1e7", 0.1, 1e7, n_rays, dtype)
    rows += camera_rows(rng, "HC2 grazing, D = 1e4 r", 1.0, 1e4, n_rays, dtype, grazing=True)
    for label, c, r in [
        ("HC3 r = 1e-3", (0, 0, 0), 1e-3),
        ("HC3 r = 1", (0, 0, 0), 1.0),
        ("HC3 r = 1 at (100, 0, 0)", (100, 0, 0), 1.0),
        ("HC3 r = 1e3", (0, 0, 0), 1e3),
        ("HC8 r = 1 at 1e4 (1, 1, 1)", (1e4, 1e4, 1e4), 1.0),
    ]:
        rows.append(self_hit_row(rng, label, c, r, n_rays, dtype))
    for label, c, r in [
        ("HC6 shell g = 1e-5, r = 1", (0, 0, 0), 1.0),
        ("HC6 shell g = 1e-5, r = 1e-3", (0, 0, 0), 1e-3),
        ("HC6 shell g = 1e-5, r = 1 at (100, 0, 0)", (100, 0, 0), 1.0),
    ]:
        rows.append(leak_row(rng, label, c, r, n_rays, dtype))
    rows += ellipsoid_rows(rng, n_rays, dtype)
    return rows


# --------------------------------------------------------------------------------------
# Output


def _cell(value: float, metric: str) -> str:
    if "error" in metric:
        return f"{value:.3g}"
    return "0" if value == 0 else f"{value:.3g}"


def format_table(rows: list[Row]) -> str:
    """The rows as a markdown table, one column per method."""
    head = ["case", "metric", *METHODS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        cells = [_cell(row.values[m], row.metric) for m in METHODS]
        lines.append("| " + " | ".join([row.case, row.metric, *cells]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Print the evidence tables, float64 then float32."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.evidence", description=__doc__.split("\n")[0]
    )
    parser.add_argument("--rays", type=int, default=2000, help="rays per case (default 2000)")
    parser.add_argument("--seed", type=int, default=2024)
    args = parser.parse_args(argv)
    for dtype in (np.float64, np.float32):
        print(f"### {np.dtype(dtype).name} ({args.rays} rays per case, seed {args.seed})\n")
        print(format_table(measure(dtype, args.rays, args.seed)))
        print()


if __name__ == "__main__":
    main()
