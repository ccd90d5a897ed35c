"""``python -m raytracer.study SCENE``: what accuracy costs in time.

The study renders one scene across the knobs that trade accuracy for time and
measures, for every setting, the wall time, the rays traced and the error against
a converged reference image:

* **knobs**, varied one at a time around a baseline (4 spp, depth 3, float64,
  regular grid, BVH default): samples per pixel (1, 4, 9, 16, 25, 36, 64), bounce
  depth (0 to 5), precision (float32, float64), regular or jittered sampling
  (fixed seed), the BVH (off, default, forced on), which changes nothing but
  time, and, only where the scene has an area light, the light samples per area
  light (1, 4, 16, 64; the baseline samples 16);
* **time**: the median wall time of ``repeat`` in-process renders of the already
  flattened world (parsing is not timed), taken in rounds over all settings, and
  rays per second; also the median CPU time of the process, which other load on
  the machine disturbs less;
* **error** against the reference (256 spp as a 16x16 regular grid, depth 8,
  256 light samples, float64), rendered once: PSNR and SSIM from
  :mod:`skimage.metrics` on the images *clipped* to [0, 1] with ``data_range=1``
  (what a viewer sees), the max and mean absolute error of the *linear*
  (unclipped) images, and the fraction of pixels whose 8-bit value
  (:func:`raytracer.io.images.to_8bit`) differs in any channel.

With ``--grid`` the knobs are not varied one at a time but combined: every
setting of spp x depth x light samples (where the scene has an area light) x
precision (:func:`~raytracer.study.sweep.grid`), so that the Pareto front and the
cheapest setting per quality level are found over combinations. With
``--scheduler ADDRESS`` (or ``local``) every setting is a task on a Dask cluster
(the ``cluster`` extra): the world is scattered once to every worker, each
setting's renders run on one worker, and the CSV's ``worker`` column says which
(``local`` for a study run in this process).

Outputs (``--out DIR``): ``study.csv`` (one row per knob and value, the baseline
in every knob's sweep), ``summary.txt`` and ``pareto.png`` (PSNR and mean
absolute error against time, the Pareto front highlighted; needs matplotlib,
the ``notebooks`` extra, and is skipped with a note without it).

Timings are measurements, never test conditions: the test suite runs
``--quick`` and checks ray counts and errors only.

The modules, in the order a study goes through them:

* :mod:`~raytracer.study.sweep`: the knobs, a :class:`Setting` per point, the
  baseline and the reference;
* :mod:`~raytracer.study.run`: rendering and timing every setting, one row each
  (:func:`run_study`, :func:`run_study_full`);
* :mod:`~raytracer.study.metrics`: the error of an image against the reference
  (:func:`compare`), the Pareto front and the cheapest setting per quality level;
* :mod:`~raytracer.study.report`: the CSV and the plain-text summary;
* :mod:`~raytracer.study.plot`: the Pareto plot (matplotlib, optional);
* :mod:`~raytracer.study.cli`: the command line.

From Python, a quick study of a scene and its Pareto front::

    from raytracer.study import pareto, run_study, short_label

    rows = run_study("scenes/many_spheres.scd", quick=True)
    print([short_label(row) for row in pareto(rows)])
"""

from raytracer.study.cli import EXIT_ERROR, EXIT_INTERRUPTED, EXIT_OK, build_parser, main
from raytracer.study.metrics import (
    QUALITY_LEVELS,
    SSIM_WINDOW,
    cheapest,
    compare,
    distinct_rows,
    pareto,
)
from raytracer.study.plot import plot_pareto
from raytracer.study.report import (
    BVH_TOLERANCE,
    knob_sentences,
    summarize,
    write_csv,
    write_outputs,
)
from raytracer.study.run import (
    COLUMNS,
    DEFAULT_REPEAT,
    DEFAULT_SIZE,
    QUICK_SIZE,
    Measurement,
    Study,
    measure,
    run_study,
    run_study_full,
)
from raytracer.study.sweep import (
    ACCELERATE,
    BASELINE,
    BVH,
    DEPTHS,
    DTYPES,
    GRID_KNOBS,
    JITTER,
    LIGHT_SAMPLES,
    QUICK_BVH,
    QUICK_DEPTHS,
    QUICK_LIGHT_SAMPLES,
    QUICK_REFERENCE,
    QUICK_SPP,
    REFERENCE,
    SEED,
    SETTING_COLUMNS,
    SPP,
    Setting,
    describe,
    for_scene,
    grid,
    grid_label,
    setting_of,
    short_label,
    sweep,
)

__all__ = [
    "ACCELERATE",
    "BASELINE",
    "BVH",
    "BVH_TOLERANCE",
    "COLUMNS",
    "DEFAULT_REPEAT",
    "DEFAULT_SIZE",
    "DEPTHS",
    "DTYPES",
    "EXIT_ERROR",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "GRID_KNOBS",
    "JITTER",
    "LIGHT_SAMPLES",
    "QUALITY_LEVELS",
    "QUICK_BVH",
    "QUICK_DEPTHS",
    "QUICK_LIGHT_SAMPLES",
    "QUICK_REFERENCE",
    "QUICK_SIZE",
    "QUICK_SPP",
    "REFERENCE",
    "SEED",
    "SETTING_COLUMNS",
    "SPP",
    "SSIM_WINDOW",
    "Measurement",
    "Setting",
    "Study",
    "build_parser",
    "cheapest",
    "compare",
    "describe",
    "distinct_rows",
    "for_scene",
    "grid",
    "grid_label",
    "knob_sentences",
    "main",
    "measure",
    "pareto",
    "plot_pareto",
    "run_study",
    "run_study_full",
    "setting_of",
    "short_label",
    "summarize",
    "sweep",
    "write_csv",
    "write_outputs",
]
