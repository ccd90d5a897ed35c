"""The evidence table shows what it claims (benchmarks/evidence.py, docs/robustness.md B1-B10).

A reduced run (200 rays per case): this implementation's columns are 0 wherever the
bar says so, and every baseline visibly fails somewhere, so the table's contrast is
real and not an artefact of the sample.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mpmath")  # the exact oracle of the evidence tool (the test extra)

from benchmarks import evidence  # found from the repository root (python -m pytest)

RAYS = 200


@pytest.fixture(scope="module")
def tables():
    """``{dtype name: {(case, metric): {method: value}}}`` of a reduced run."""
    out = {}
    for dtype in (np.float64, np.float32):
        rows = evidence.measure(dtype, n_rays=RAYS, seed=7)
        out[np.dtype(dtype).name] = {(r.case, r.metric): r.values for r in rows}
    return out


SHARES = ("misclassified %", "self-hits %", "leaks %", "missed %")


def test_this_implementation_meets_the_bar_in_float64(tables):
    """B1 (misclassified), B4 (self-hits), B5 (leaks), HC9 (missed): all 0; B2: <= 8u."""
    rows = tables["float64"]
    for (case, metric), values in rows.items():
        if metric in SHARES:
            assert values["this"] == 0, (case, metric, values["this"])
    for case in ("HC1 r = 1e-3, D = 1e4", "HC1 r = 0.1, D = 1e7", "HC9 ellipsoid S(1e-4, 1, 1e4)"):
        assert rows[case, "max rel. t error / u"]["this"] <= 8


def test_this_implementation_meets_the_bar_in_float32_where_promised(tables):
    """B10: float32 self-hits 0 for coordinates up to ~1e3; no leaks where ``g r >= 64u(|p|+r)``."""
    rows = tables["float32"]
    for case in ("HC3 r = 1e-3", "HC3 r = 1", "HC3 r = 1 at (100, 0, 0)", "HC3 r = 1e3"):
        assert rows[case, "self-hits %"]["this"] == 0, case
    for case in ("HC6 shell g = 1e-5, r = 1", "HC6 shell g = 1e-5, r = 1e-3"):
        assert rows[case, "leaks %"]["this"] == 0, case


def test_the_baselines_fail_where_the_research_says(tables):
    """The contrast is real: each baseline fails somewhere in the reduced sample too."""
    f64, f32 = tables["float64"], tables["float32"]
    # The textbook formula: false hits on small far spheres, grazing rays, ellipsoids.
    assert f64["HC1 r = 0.1, D = 1e7", "misclassified %"]["textbook"] > 10
    assert f64["HC2 grazing, D = 1e4 r", "misclassified %"]["textbook"] > 0
    assert f64["HC1 r = 1e-3, D = 1e4", "max rel. t error / u"]["textbook"] > 1e4
    assert f64["HC9 ellipsoid S(1e-4, 1, 1e4)", "missed %"]["textbook"] > 5
    # No offset at all: about half of the spawned rays hit their own sphere.
    for (case, metric), values in f64.items():
        if metric == "self-hits %":
            assert values["textbook"] > 20, case
    # Fixed epsilons lose a thin shell (light leaks) in both precisions...
    for table in (f64, f32):
        for method in ("t_min = 1e-4", "+1e-4 n"):
            assert table["HC6 shell g = 1e-5, r = 1", "leaks %"][method] > 50, method
    # ...and are too small for large scenes in float32 (acne).
    for method in ("t_min = 1e-4", "+1e-4 n"):
        assert f32["HC3 r = 1e3", "self-hits %"][method] > 20, method


def test_main_prints_both_tables(capsys):
    """``python -m benchmarks.evidence`` prints a markdown table per precision."""
    evidence.main(["--rays", "40"])
    out = capsys.readouterr().out
    assert "### float64" in out and "### float32" in out
    header = "| case | metric | textbook | t_min = 1e-4 | +1e-4 n | this |"
    assert out.count(header) == 2
    lines = [line for line in out.splitlines() if line.startswith("| HC")]
    assert len(lines) == 2 * len(evidence.measure(np.float64, n_rays=8))
