"""Shared fixtures: the course's scene files in ``../shared`` (skipped when absent).

The course files live in the ``shared`` directory beside the repository root
(``<repo>/../shared/cs148/scenes``). They are test inputs, not part of the project,
so every test that reads them skips cleanly on a machine without them.

* ``shared_dir``: the ``shared`` directory (the test is skipped if it does not exist);
* ``course_scene``: a function ``course_scene(name) -> Path`` for a file under
  ``shared/cs148/scenes``, e.g. ``course_scene("berkeley/ellipsoids.scd")``;
* ``course_scd``: a test that asks for this argument runs once per course ``.scd``
  file without an ``Include`` (relative name such as ``"scene1.scd"``).

Tests that use any of these get the ``shared`` marker (``-m "not shared"`` leaves them out).
"""

from pathlib import Path

import pytest

SHARED_DIR = Path(__file__).resolve().parents[1].parent / "shared"
COURSE_SCENES = SHARED_DIR / "cs148" / "scenes"


def sphere_only_course_scenes() -> list[str]:
    """Course ``.scd`` files (also under ``berkeley/``) that include no mesh."""
    if not COURSE_SCENES.is_dir():
        return []
    files = sorted(COURSE_SCENES.glob("*.scd")) + sorted(COURSE_SCENES.glob("berkeley/*.scd"))
    return [
        p.relative_to(COURSE_SCENES).as_posix() for p in files if "Include" not in p.read_text()
    ]


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The ``shared`` directory beside the repository; skips the test without it."""
    if not SHARED_DIR.is_dir():
        pytest.skip(f"the course files are not available ({SHARED_DIR} does not exist)")
    return SHARED_DIR


@pytest.fixture(scope="session")
def course_scene(shared_dir):
    """``course_scene(name)``: the path of a course scene file; skips if it is missing."""

    def path(name: str) -> Path:
        p = shared_dir / "cs148" / "scenes" / name
        if not p.is_file():
            pytest.skip(f"course scene {name} is not available")
        return p

    return path


def pytest_generate_tests(metafunc):
    # An empty list makes pytest report the test as skipped ("got empty parameter set").
    if "course_scd" in metafunc.fixturenames:
        names = sphere_only_course_scenes()
        metafunc.parametrize("course_scd", names, ids=names)


def pytest_collection_modifyitems(items):
    uses_shared = {"shared_dir", "course_scene", "course_scd"}
    for item in items:
        if uses_shared & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.shared)
