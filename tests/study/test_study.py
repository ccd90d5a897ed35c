"""The accuracy-versus-time study, ``python -m raytracer.study`` (issue 8).

Everything here runs the quick mode and checks plumbing and sanity by ray counts
and errors. No test looks at a timing: times are measurements, not properties.
The plot needs matplotlib (the ``notebooks`` extra): its test skips without it,
and the study itself must work without it (CSV and summary, no plot).
"""

import csv
import itertools
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from raytracer.core.errors import SceneWarning
from raytracer.jobs.render import as_world
from raytracer.study import (
    BVH_TOLERANCE,
    COLUMNS,
    QUICK_SIZE,
    build_parser,
    cheapest,
    compare,
    main,
    pareto,
    run_study,
    run_study_full,
    short_label,
    summarize,
    sweep,
    write_csv,
    write_outputs,
)
from tests.helpers import REPO


def grid_scene() -> str:
    """A mirror between two matte spheres, 24 small spheres behind (> 16: a BVH).

    Well conditioned (coordinates below 15, nothing smaller than 0.5, no surfaces
    touching), so float32 and float64 agree and the BVH cannot meet a tie.
    """
    balls = "\n".join(
        f"    (I b{i}{j} ball (T {1.5 * i - 3.75:.2f} {1.5 * j - 2.25:.2f} -13))"
        for i in range(6)
        for j in range(4)
    )
    return f"""(Material mirror (color .9 .9 .9) (ma .05) (ml .1) (ms .5) (msp 60) (mr .9))
(Material coral (color .9 .45 .35) (ma .3) (ml .7) (ms .2) (msp 10) (mr 0))
(Material sky (color .35 .5 .9) (ma .3) (ml .7) (ms .2) (msp 10) (mr 0))
(Sphere m (radius 1.5) (material mirror))
(Sphere big (radius 1.6) (material coral))
(Sphere other (radius 1.6) (material sky))
(Sphere ball (radius .5) (material coral))
(Light amb (type 0) (color .4 .4 .4))
(Light sun (type 1) (color .6 .6 .5))
(Light bulb (type 2) (color 3 3 3) (falloff 1) (deaddistance 1))
(Camera eye (l -1) (r 1) (b -1) (t 1) (n 2))
(G world
    (I cam eye)
    (I a amb)
    (I d sun (R -30 1 0 0))
    (I p bulb (T 2 3 -4))
    (I centre m (T 0 0 -7))
    (I left big (T -3.3 0 -6.5))
    (I right other (T 3.3 0 -6.5))
{balls})
(Render world)
"""


# A red ball over a floor under a large square light (type 3, side 3): its shadow is
# mostly penumbra, which a single light sample renders as a hard shadow.
SOFT_SHADOW = """(Material white (color .8 .8 .8) (ma .2) (ml .8) (ms 0) (msp 10) (mr 0))
(Material red (color .9 .3 .3) (ma .2) (ml .8) (ms 0) (msp 10) (mr 0))
(Sphere floor (radius 100) (material white))
(Sphere ball (radius .8) (material red))
(Light amb (type 0) (color .2 .2 .2))
(Light panel (type 3) (color 6 6 6) (falloff 1) (deaddistance .5) (size 3))
(Camera eye (l -1) (r 1) (b -1) (t 1) (n 1.5))
(G world
    (I cam eye)
    (I a amb)
    (I p panel (T 0 3 -5))
    (I f floor (T 0 -101.5 -5))
    (I b ball (T 0 -.3 -5)))
(Render world)
"""

# A glass ball (index 1.5) in front of a matte one, lit by a point light.
GLASS = """(Material glass (color .8 .8 .8) (ma 0) (ml 0) (ms .05) (msp 40) (mt .9) (mtn 1.5))
(Material coral (color .9 .45 .35) (ma .3) (ml .7) (ms .2) (msp 10) (mr 0))
(Sphere g (radius 1.2) (material glass))
(Sphere back (radius 2) (material coral))
(Light amb (type 0) (color .3 .3 .3))
(Light bulb (type 2) (color 3 3 3) (falloff 1) (deaddistance 1))
(Camera eye (l -1) (r 1) (b -1) (t 1) (n 2))
(G world
    (I cam eye)
    (I a amb)
    (I p bulb (T 2 3 -2))
    (I front g (T 0 0 -5))
    (I behind back (T .8 .5 -10)))
(Render world)
"""

# A scene error at line 3, column 21: an undefined material.
BAD = """(Material m (color 1 1 1))
(Camera c)
(Sphere s (material nothing))
(G g (I c1 c) (I s1 s))
(Render g)
"""


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "grid.scd"
    path.write_text(grid_scene())
    return path


@pytest.fixture(scope="module")
def study(scene_file):
    return run_study_full(scene_file, quick=True)


@pytest.fixture(scope="module")
def soft_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("study") / "soft.scd"
    path.write_text(SOFT_SHADOW)
    return path


@pytest.fixture(scope="module")
def soft_study(soft_file):
    """The full sweep (light samples 1 to 64) at 16x16, against a 4 spp reference.

    The reference differs from the light-samples rows in its light samples only (its
    depth 8 adds nothing: there are no mirrors), so their errors are those of the
    light sampling alone; 4 spp also keeps the reference cheap.
    """
    return run_study_full(soft_file, size=(16, 16), repeat=1, reference={"spp": 4})


def by_knob(rows, knob):
    return sorted((r for r in rows if r["knob"] == knob), key=lambda r: str(r[knob]))


def one(rows, knob, value):
    (row,) = [r for r in rows if r["knob"] == knob and r[knob] == value]
    return row


# --------------------------------------------------------------------------------------
# The rows


def test_one_row_per_knob_and_value_with_every_column(study):
    rows = study.rows
    assert [(r["knob"], r["value"]) for r in rows] == [
        (knob, getattr(s, knob)) for knob, s in sweep(quick=True)
    ]
    for row in rows:
        assert tuple(row) == COLUMNS
        assert row["value"] == row[row["knob"]]
    assert study.size == QUICK_SIZE and study.repeat == 1
    assert (study.reference.spp, study.reference.depth) == (64, 6)
    assert study.warnings == []


def test_the_study_reports_the_worlds_primitives_per_kind(study, scene_file):
    counts = as_world(scene_file).primitive_counts()
    assert study.primitives == dict(counts)
    assert sum(study.primitives.values()) == 3 + 24  # three large spheres, 24 small ones


def test_camera_rays_are_pixels_times_samples(study):
    w, h = study.size
    for row in study.rows:
        assert row["camera_rays"] == w * h * row["spp"]
        kinds = ("camera_rays", "shadow_rays", "bounce_rays", "refraction_rays")
        assert row["rays"] == sum(row[k] for k in kinds)
        assert row["refraction_rays"] == 0  # no glass
    rays = [r["rays"] for r in sorted(by_knob(study.rows, "spp"), key=lambda r: r["spp"])]
    assert rays == sorted(rays) and len(set(rays)) == len(rays)


def test_depth_zero_traces_no_bounce_rays(study):
    depth = {r["depth"]: r for r in by_knob(study.rows, "depth")}
    assert depth[0]["bounce_rays"] == 0
    assert all(r["bounce_rays"] > 0 for d, r in depth.items() if d > 0)


def test_more_samples_never_increase_the_error_beyond_noise(study):
    spp = sorted(by_knob(study.rows, "spp"), key=lambda r: r["spp"])
    for fewer, more in itertools.pairwise(spp):
        assert more["psnr"] >= fewer["psnr"] - 0.5
        assert more["mean_abs"] <= fewer["mean_abs"] * 1.1
    assert spp[-1]["psnr"] > spp[0]["psnr"]


def test_deeper_bounces_converge(study):
    depth = sorted(by_knob(study.rows, "depth"), key=lambda r: r["depth"])
    shallow, deep = depth[0], depth[-1]
    assert deep["mean_abs"] <= shallow["mean_abs"]
    assert deep["psnr"] >= shallow["psnr"]


def test_the_bvh_changes_nothing_but_time(study):
    off, default = one(study.rows, "bvh", "off"), one(study.rows, "bvh", "default")
    assert off["rays"] == default["rays"]
    for key in ("psnr", "ssim", "max_abs", "mean_abs"):
        assert off[key] == pytest.approx(default[key], rel=1e-9, abs=1e-12)
    assert off["frac_8bit"] == default["frac_8bit"]
    assert all(d <= BVH_TOLERANCE and f == 0 for d, f in study.bvh_difference.values())
    assert "changes only time" in " ".join(summarize(study).split())  # the text is wrapped


def test_float32_and_float64_agree_on_a_well_conditioned_scene(study):
    f32, f64 = one(study.rows, "dtype", "float32"), one(study.rows, "dtype", "float64")
    assert f32["psnr"] == pytest.approx(f64["psnr"], abs=0.1)
    assert f32["mean_abs"] == pytest.approx(f64["mean_abs"], rel=0.01)
    assert abs(f32["frac_8bit"] - f64["frac_8bit"]) <= 0.01


def test_jitter_moves_samples_but_keeps_their_number(study):
    regular, jittered = one(study.rows, "jitter", False), one(study.rows, "jitter", True)
    assert jittered["camera_rays"] == regular["camera_rays"]
    assert jittered["mean_abs"] != regular["mean_abs"]


# --------------------------------------------------------------------------------------
# Light samples: a knob where the scene has an area light, and only there


def test_light_samples_are_a_knob_only_with_an_area_light(study, soft_study):
    assert soft_study.area_lights == 1 and study.area_lights == 0
    assert "light_samples" in {r["knob"] for r in soft_study.rows}
    assert "light_samples" not in {r["knob"] for r in study.rows}
    # Without an area light the light samples change nothing and are not recorded.
    assert all(r["light_samples"] is None for r in study.rows)
    assert study.reference.light_samples is None
    assert "light samples" not in summarize(study)
    assert [(r["knob"], r["value"]) for r in soft_study.rows] == [
        (knob, getattr(s, knob)) for knob, s in sweep(area_lights=True)
    ]


def test_light_sample_rows_have_their_values(soft_study):
    light = by_knob(soft_study.rows, "light_samples")
    assert sorted(r["light_samples"] for r in light) == [1, 4, 16, 64]
    assert all(r["value"] == r["light_samples"] for r in light)
    # Every other knob keeps the baseline's 16; the reference samples more than any.
    assert {r["light_samples"] for r in soft_study.rows if r["knob"] != "light_samples"} == {16}
    assert soft_study.reference.light_samples == 256
    quick = sweep(quick=True, area_lights=True)
    assert [s.light_samples for k, s in quick if k == "light_samples"] == [1, 4, 16]


def test_light_samples_cost_shadow_rays_and_buy_accuracy(soft_study):
    light = sorted(by_knob(soft_study.rows, "light_samples"), key=lambda r: r["light_samples"])
    # The same camera rays; shadow rays about N per lit shading point.
    assert len({r["camera_rays"] for r in light}) == 1
    for fewer, more in itertools.pairwise(light):
        ratio = more["shadow_rays"] / fewer["shadow_rays"]
        assert 2 < ratio < 8  # 4x the samples
        assert more["mean_abs"] < fewer["mean_abs"]
        assert more["psnr"] > fewer["psnr"]
    assert light[0]["frac_8bit"] > light[-1]["frac_8bit"]


def test_the_summary_has_a_light_samples_sentence(soft_study, tmp_path):
    text = " ".join(summarize(soft_study).split())  # the text is wrapped
    assert "Light samples per area light (1 to 64" in text
    assert "256 light samples (16x16 regular grid)" in text  # the reference
    assert "BVH default, 16 light samples." in text  # the baseline
    assert "no mirrors or glass" in text  # depth on this scene
    with write_outputs(soft_study, tmp_path)["csv"].open() as f:
        cells = [r["light_samples"] for r in csv.DictReader(f)]
    assert set(cells) == {"1", "4", "16", "64"}


def test_the_quick_study_of_an_area_light_samples_up_to_16(soft_file, study, tmp_path):
    quick = run_study_full(soft_file, quick=True, size=(12, 12))
    light = by_knob(quick.rows, "light_samples")
    assert sorted(r["light_samples"] for r in light) == [1, 4, 16]
    assert quick.reference.light_samples == 64
    # Without an area light the CSV's light_samples cells are empty.
    with write_csv(study.rows, tmp_path / "grid.csv").open() as f:
        assert {r["light_samples"] for r in csv.DictReader(f)} == {""}


def test_depth_counts_refraction_rays_in_glass(tmp_path):
    path = tmp_path / "glass.scd"
    path.write_text(GLASS)
    found = run_study_full(path, quick=True, size=(12, 12), reference={"spp": 4})
    depth = {r["depth"]: r for r in by_knob(found.rows, "depth")}
    assert depth[0]["refraction_rays"] == 0
    assert all(depth[d]["refraction_rays"] > 0 for d in (1, 3))
    assert depth[3]["mean_abs"] < depth[0]["mean_abs"]
    assert "refraction rays" in " ".join(summarize(found).split())


def test_a_reference_equal_to_a_setting_gives_infinite_psnr(scene_file, tmp_path):
    rows = run_study(scene_file, quick=True, size=(16, 16), reference={"spp": 4, "depth": 3})
    baseline = one(rows, "spp", 4)
    assert baseline["psnr"] == math.inf
    assert (baseline["max_abs"], baseline["frac_8bit"]) == (0.0, 0.0)
    best = cheapest(rows)["all"]  # which of the exact settings is fastest is a timing
    assert best["frac_8bit"] == 0 and best["psnr"] >= 40
    path = write_csv(rows, tmp_path / "study.csv")
    with path.open() as f:
        written = list(csv.DictReader(f))
    assert written[1]["psnr"] == "inf" and float(written[1]["psnr"]) == math.inf


def test_a_reference_image_of_the_wrong_shape_is_refused(scene_file):
    with pytest.raises(ValueError, match="shape"):
        run_study(scene_file, quick=True, reference=np.zeros((8, 8, 3)))


def test_compare_on_known_differences():
    ref = np.full((16, 16, 3), 0.5)
    image = ref.copy()
    image[0, 0] = [3.0, 0.5, 0.5]  # far above 1: clipped for PSNR/SSIM, not for abs error
    e = compare(image, ref)
    assert e["max_abs"] == pytest.approx(2.5)
    assert e["mean_abs"] == pytest.approx(2.5 / (16 * 16 * 3))
    assert e["frac_8bit"] == pytest.approx(1 / 256)
    mse = 0.5**2 / (16 * 16 * 3)  # of the clipped images
    assert e["psnr"] == pytest.approx(10 * math.log10(1 / mse))
    assert 0 < e["ssim"] < 1
    assert compare(ref, ref)["ssim"] == pytest.approx(1.0)


# --------------------------------------------------------------------------------------
# Pareto front and cheapest setting, on hand-made rows


def row(spp, seconds, psnr, ssim=0.9, frac=0.5, depth=3, bvh="default", knob="spp"):
    return {
        "knob": knob,
        "spp": spp,
        "depth": depth,
        "dtype": "float64",
        "jitter": False,
        "bvh": bvh,
        "seconds": seconds,
        "rays": spp * 100,
        "psnr": psnr,
        "ssim": ssim,
        "frac_8bit": frac,
    }


HAND_MADE = [
    row(1, 1.0, 20.0),
    row(4, 2.0, 30.0),
    row(4, 2.0, 30.0, knob="depth"),  # the baseline again, in another knob's sweep
    row(9, 2.5, 28.0),  # slower and worse than spp 4: dominated
    row(16, 4.0, 41.0, ssim=0.985),
    row(36, 6.0, 45.0, ssim=0.995),
    row(64, 9.0, math.inf, ssim=1.0, frac=0.0),
    row(4, 3.0, 30.0, bvh="off", knob="bvh"),  # as accurate as spp 4, slower: dominated
]


def test_pareto_front_of_hand_made_rows():
    front = pareto(HAND_MADE)
    assert [(r["spp"], r["seconds"]) for r in front] == [
        (1, 1.0),
        (4, 2.0),
        (16, 4.0),
        (36, 6.0),
        (64, 9.0),
    ]
    assert front[1] is HAND_MADE[1]  # the first of duplicate settings, not a copy
    for r in HAND_MADE:
        dominated = any(
            o["seconds"] <= r["seconds"] and o["psnr"] >= r["psnr"] and o is not r for o in front
        )
        assert (r in front) or dominated


def test_pareto_treats_psnrs_within_the_tolerance_as_equal():
    same = [row(4, 1.0, 30.0), row(4, 2.0, 30.005, bvh="off")]  # equal up to rounding
    assert pareto(same) == [same[0]]
    assert pareto(same, tolerance=0.0) == same


def test_cheapest_of_hand_made_rows():
    best = cheapest(HAND_MADE)
    assert set(best) == {"psnr", "ssim", "frac_8bit", "all"}
    assert best["psnr"]["spp"] == 16
    assert best["ssim"]["spp"] == 36
    assert best["frac_8bit"]["spp"] == 64
    assert best["all"]["spp"] == 64
    assert cheapest(HAND_MADE, psnr=50.0, ssim=0.5)["psnr"]["spp"] == 64
    nothing = cheapest(HAND_MADE[:2])
    assert nothing == {"psnr": None, "ssim": None, "frac_8bit": None, "all": None}


def test_cheapest_agrees_with_pareto(study):
    """The cheapest row reaching a PSNR level is on the front (by definition of both)."""
    front = pareto(study.rows)
    for level in (20.0, 30.0, 40.0):
        best = cheapest(study.rows, psnr=level)["psnr"]
        if best is not None:
            assert best["psnr"] >= level
            assert any(r["seconds"] <= best["seconds"] and r["psnr"] >= level for r in front)


def test_short_labels():
    assert short_label(row(4, 1, 1)) == "baseline"
    assert short_label(row(16, 1, 1)) == "spp 16"
    assert short_label(row(4, 1, 1, bvh="off")) == "BVH off"
    assert short_label({**row(4, 1, 1), "light_samples": 64}) == "light samples 64"
    assert short_label({**row(4, 1, 1), "light_samples": None}) == "baseline"


# --------------------------------------------------------------------------------------
# Outputs


def test_csv_and_summary_are_written(study, tmp_path):
    written = write_outputs(study, tmp_path / "out")
    with written["csv"].open() as f:
        reader = csv.reader(f)
        header, *lines = list(reader)
    assert tuple(header) == COLUMNS
    assert len(lines) == len(study.rows)
    assert all(len(line) == len(COLUMNS) for line in lines)
    summary = written["summary"].read_text()
    for text in (
        "Reference: 64 spp (8x8 regular grid), depth 6, float64",
        "clipped to [0, 1]",
        "PSNR >= 40 dB:",
        "SSIM >= 0.99:",
        "zero 8-bit differences:",
        "Samples per pixel",
        "Bounce depth",
        "Precision",
        "Sampling",
        "BVH",
        "Pareto front",
    ):
        assert text in summary


def test_the_plot_is_a_png(study, tmp_path):
    pytest.importorskip("matplotlib")
    written = write_outputs(study, tmp_path)
    assert written["plot"] == tmp_path / "pareto.png"
    assert written["plot"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_without_matplotlib_the_plot_is_skipped_with_a_note(study, tmp_path, monkeypatch, capsys):
    for name in ("matplotlib", "matplotlib.backends.backend_agg", "matplotlib.figure"):
        monkeypatch.setitem(sys.modules, name, None)  # None in sys.modules: ImportError
    written = write_outputs(study, tmp_path)
    assert set(written) == {"csv", "summary"}
    assert not (tmp_path / "pareto.png").exists()
    assert "matplotlib is not installed" in capsys.readouterr().err


# --------------------------------------------------------------------------------------
# The command line


def test_cli_runs_the_quick_study(scene_file, tmp_path, capsys):
    out = tmp_path / "result"
    assert main([str(scene_file), "--quick", "--out", str(out), "--quiet"]) == 0
    stdout, stderr = capsys.readouterr()
    assert stdout.startswith("Accuracy versus time: grid.scd at 32x32 (--quick), median of 1")
    assert str(out / "study.csv") in stdout
    # --quiet: nothing on stderr, but for the note that the plot needs matplotlib.
    assert [line for line in stderr.splitlines() if "matplotlib is not installed" not in line] == []
    assert (out / "study.csv").is_file() and (out / "summary.txt").is_file()


def test_cli_size_and_repeat(scene_file, tmp_path, capsys):
    out = tmp_path / "sized"
    args = [str(scene_file), "--quick", "--out", str(out), "--size", "12x8", "--repeat", "2"]
    assert main(args) == 0
    stdout, stderr = capsys.readouterr()
    assert "at 12x8 (--quick), median of 2" in stdout
    assert "reference:" in stderr  # progress lines without --quiet
    with (out / "study.csv").open() as f:
        first = next(csv.DictReader(f))
    assert int(first["camera_rays"]) == 12 * 8 * int(first["spp"])


def test_cli_reports_a_scene_error_as_file_line_col(tmp_path, capsys):
    bad = tmp_path / "bad.scd"
    bad.write_text(BAD)
    assert main([str(bad), "--quick", "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert re.fullmatch(rf"{re.escape(str(bad))}:3:\d+: .*undefined material.*", err[-1])


def test_cli_reports_a_missing_file(tmp_path, capsys):
    assert main([str(tmp_path / "none.scd"), "--out", str(tmp_path / "out")]) == 1
    assert "cannot read scene file" in capsys.readouterr().err


def test_python_dash_m_raytracer_study_runs(tmp_path):
    """The package's ``__main__``: the command a user types, in a fresh process."""
    done = subprocess.run(
        [sys.executable, "-m", "raytracer.study", "--help"],
        capture_output=True,
        text=True,
        check=False,
        cwd=REPO,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: python -m raytracer.study")


def test_cli_help_documents_every_flag(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    flags = {flag for action in build_parser()._actions for flag in action.option_strings}
    expected = {"-h", "--help", "--out", "--size", "--repeat", "--quick", "--workers", "--quiet"}
    expected |= {"--grid", "--scheduler"}  # issue 17: the grid, and settings as Dask tasks
    expected |= {"--tint-glass"}  # issue 25: tinted glass, as the renderer's option
    assert flags == expected  # every flag of the single-module study is kept
    for action in build_parser()._actions:
        for flag in action.option_strings:
            assert flag in text
        assert action.help
    with pytest.raises(SystemExit) as info:
        main(["x.scd", "--size", "big"])
    assert info.value.code == 2


# --------------------------------------------------------------------------------------
# Course scenes


@pytest.mark.shared
def test_course_scene1_quick(course_scene):
    rows = run_study(course_scene("scene1.scd"), quick=True, size=(24, 24))
    spp = sorted(by_knob(rows, "spp"), key=lambda r: r["spp"])
    assert [r["camera_rays"] for r in spp] == [24 * 24 * r["spp"] for r in spp]
    assert spp[-1]["psnr"] >= spp[0]["psnr"] - 0.5
    depth = sorted(by_knob(rows, "depth"), key=lambda r: r["depth"])
    assert depth[0]["bounce_rays"] == 0
    assert depth[-1]["mean_abs"] <= depth[0]["mean_abs"]


@pytest.mark.shared
def test_course_scene_warnings_are_recorded_and_reissued_once(course_scene):
    with pytest.warns(SceneWarning, match="undefined 'dir'") as caught:
        rows = run_study(course_scene("scene3.scd"), quick=True, size=(16, 16))
    assert len([w for w in caught if w.category is SceneWarning]) == 1
    assert len(rows) == len(sweep(quick=True))
