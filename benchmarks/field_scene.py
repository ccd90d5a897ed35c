"""Write ``scenes/field.scd``: 100 tori and 100 superquadrics, the speed case of issue 15.

``python -m benchmarks.field_scene`` (from the repository root) writes the scene again;
it is deterministic, so the file in ``scenes/`` is what this prints.
"""

from __future__ import annotations

import sys
from pathlib import Path

HEADER = """\
# 100 tori and 100 superquadrics, mirrored and shadowed: the primitives' speed case.
(Material steel (color .8 .82 .85) (ma .1) (ml .3) (ms .6) (msp 120) (msm .3) (mr .5))
(Material brass (color .85 .65 .3) (ma .25) (ml .6) (ms .5) (msp 60) (msm .8) (mr .1))
(Material clay (color .75 .4 .3) (ma .3) (ml .7) (ms .2) (msp 20) (msm 0) (mr 0))
(Material floor (color .7 .72 .75) (ma .3) (ml .7) (ms .1) (msp 10) (msm 0) (mr .15))
(Sphere ground (radius 1000) (material floor))
(Torus ring (major .35) (minor .1) (material steel))
(Superquadric box (exponents .3 .3) (material brass))
(Superquadric pillow (exponents 1 .4) (material clay))
(Superquadric star (exponents 2.5 2.5) (material brass))
(Light amb (type 0) (color .15 .15 .16))
(Light sun (type 1) (color .5 .48 .45))
(Light lamp (type 2) (color 12 11.5 11) (falloff 1) (deaddistance 1))
(Camera eye (l -1) (r 1) (b -1) (t 1) (n 1.6))
"""

SHAPES = ("box", "pillow", "star")


def scene() -> str:
    """The scene's text: tori on the left half of a 20 x 10 grid, superquadrics on the right."""
    rows = ["(G world", "    (I cam eye (R -35 1 0 0) (T 0 6.5 6.5))"]
    rows.append("    (I a amb) (I s sun (R -55 1 0 0) (R 30 0 1 0)) (I l lamp (T -2 7 2))")
    rows.append("    (I floor ground (T 0 -1000 0))")
    for i in range(10):
        for j in range(10):
            x, z = -4.75 + 0.9 * j, -8.5 + 0.9 * i
            tilt = (37 * (i * 10 + j)) % 90
            rows.append(f"    (I t{i}_{j} ring (R {tilt} 1 0 0) (T {x:.2f} .45 {z:.2f}))")
    for i in range(10):
        for j in range(10):
            x, z = 0.35 + 0.9 * j, -8.5 + 0.9 * i
            shape = SHAPES[(i + 2 * j) % 3]
            turn = (23 * (i * 10 + j)) % 90
            rows.append(
                f"    (I q{i}_{j} {shape} (S .3 .3 .3) (R {turn} 0 1 0) (T {x:.2f} .3 {z:.2f}))"
            )
    rows[-1] += ")"
    return HEADER + "\n".join(rows) + "\n(Render world)\n"


def main() -> int:
    """Write the scene beside the others."""
    path = Path(__file__).resolve().parents[1] / "scenes" / "field.scd"
    path.write_text(scene())
    sys.stdout.write(f"wrote {path}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
