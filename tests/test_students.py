"""The compatibility corpus (issue 16 item 8): every student scene file renders.

Each ``.scd`` file under ``../shared/cs148/students/`` (files students of the course wrote,
see its README) is read as its author meant it (:data:`benchmarks.contact_sheet.OPTIONS`:
the dialect, folders for paths) and rendered small (24 x 24, one sample, depth 1). It must
render without error, with a finite image that is not all black, and give no warning but
those :data:`WARNINGS` expects of it: a warning that a command or key is unknown means a
feature the file uses is not read.

The module is skipped without ``../shared``.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import raytracer
from benchmarks.contact_sheet import STUDENTS, load_options, student_files
from raytracer.scene import load_scene

if not STUDENTS.is_dir():
    pytest.skip(f"the student files are not available ({STUDENTS})", allow_module_level=True)

pytestmark = pytest.mark.shared

# The warnings a file gives by design: one of these in each of its warnings' text.
WARNINGS = {
    # The students' own files instance a light they never define.
    "Aakash1312+CS421_Project/data/triangle.scd": ["instance 'dir1' of undefined 'dir'"],
    "Aakash1312+RayTracer/data/cylinder.scd": ["instance 'dir1' of undefined 'dir'"],
    "Aakash1312+RayTracer/data/lens.scd": ["instance 'dir1' of undefined 'dir'"],
    # Bump maps are not rendered: said once each (in the MTL library too).
    "mzinger+RayTracer/tests/city.scd": ["map_Bump"],
    "mzinger+RayTracer/tests/scene1.scd": [
        "TextureBumpMap (bump mapping from an image) is not rendered",
        "PerlinBumpMap (bump mapping from Perlin noise) is not rendered",
    ],
}


def _params():
    return [p.relative_to(STUDENTS).as_posix() for p in student_files()]


@pytest.mark.parametrize("name", _params())
def test_student_file_renders(name):
    path = STUDENTS / name
    options, _ = load_options(name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scene = load_scene(path, **options)
        image = raytracer.render(scene, size=(24, 24), spp=1, depth=1)
    assert image.shape == (24, 24, 3)
    assert np.isfinite(image).all() and image.max() > 0.02
    expected = WARNINGS.get(name, [])
    unexpected = [str(w.message) for w in caught if not any(e in str(w.message) for e in expected)]
    assert unexpected == [], f"{name} gave unexpected warnings"


def test_the_corpus_is_there_and_every_table_entry_names_a_file():
    names = {p.relative_to(STUDENTS).as_posix() for p in student_files()}
    assert len(names) >= 11
    assert set(WARNINGS) <= names
    from benchmarks.contact_sheet import OPTIONS

    assert set(OPTIONS) <= names


def test_the_contact_sheet_captions_every_file(tmp_path):
    from benchmarks.contact_sheet import main

    out = tmp_path / "sheet.png"
    assert main([str(out), "--size", "16", "--depth", "0", "--columns", "6"]) == 0
    import imageio.v3 as iio

    sheet = iio.imread(out)
    # Two rows of six tiles of 16 + 12 pixels, each over its caption.
    assert sheet.shape[1] == 6 * (16 + 12) and sheet.shape[0] > 2 * (16 + 12)
