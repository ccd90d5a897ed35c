"""The files a render writes: raytracer.io.outputs (issue 18 item 6)."""

import os
import signal

import numpy as np
import pytest

from raytracer.core import interrupts
from raytracer.io.images import write_image
from raytracer.io.outputs import Outputs, check_outputs, target


def names(folder):
    return sorted(p.name for p in folder.iterdir())


def test_an_output_may_not_be_another_output(tmp_path):
    with pytest.raises(ValueError, match=r"the --stats file '.*' is the same file as the image"):
        check_outputs([("the image", tmp_path / "a.png"), ("the --stats file", tmp_path / "a.png")])


def test_the_same_file_by_another_spelling_or_a_hard_link_collides(tmp_path):
    scene = tmp_path / "s.scd"
    scene.write_text("x")
    os.link(scene, tmp_path / "hard.png")
    (tmp_path / "sub").mkdir()
    for spelling in (tmp_path / "hard.png", tmp_path / "sub" / ".." / "s.scd"):
        with pytest.raises(ValueError, match=r"is the scene file .*: refusing to write over"):
            check_outputs([("the image", spelling)], [("the scene file", scene)])


def test_a_missing_folder_a_folder_and_an_unwritable_place_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"cannot write the image '.*o\.png': folder '.*no'"):
        check_outputs([("the image", tmp_path / "no" / "o.png")])
    with pytest.raises(ValueError, match="it is a folder"):
        check_outputs([("the image", tmp_path)])
    with pytest.raises(ValueError, match=r"cannot write the image '/proc/o\.png': "):
        check_outputs([("the image", "/proc/o.png")])
    assert names(tmp_path) == []  # the probe of each folder leaves nothing


def test_writing_through_a_symbolic_link_replaces_its_target(tmp_path):
    (tmp_path / "real.png").write_bytes(b"old")
    (tmp_path / "link.png").symlink_to("real.png")
    assert target(tmp_path / "link.png") == tmp_path / "real.png"
    write_image(tmp_path / "link.png", np.zeros((2, 3, 3)))
    assert (tmp_path / "link.png").is_symlink()
    assert (tmp_path / "real.png").read_bytes()[1:4] == b"PNG"
    assert names(tmp_path) == ["link.png", "real.png"]


def test_nothing_replaces_anything_before_the_commit(tmp_path):
    (tmp_path / "a").write_bytes(b"old a")
    with Outputs() as out:
        with out.open(tmp_path / "a") as f:
            f.write(b"new a")
        with out.open(tmp_path / "b") as f:
            f.write(b"new b")
        assert (tmp_path / "a").read_bytes() == b"old a" and not (tmp_path / "b").exists()
        out.commit()
    assert (tmp_path / "a").read_bytes() == b"new a" and (tmp_path / "b").read_bytes() == b"new b"
    assert names(tmp_path) == ["a", "b"]


def test_an_error_before_the_commit_leaves_everything_as_it_was(tmp_path):
    (tmp_path / "a").write_bytes(b"old a")
    with pytest.raises(RuntimeError), Outputs() as out:
        with out.open(tmp_path / "a") as f:
            f.write(b"new a")
        with out.open(tmp_path / "b") as f:
            f.write(b"half")
            raise RuntimeError("the encoder failed")
    assert names(tmp_path) == ["a"] and (tmp_path / "a").read_bytes() == b"old a"


def test_a_temporary_file_that_cannot_be_made_names_the_path_given(tmp_path):
    with pytest.raises(OSError) as info, Outputs() as out, out.open(tmp_path / "no" / "x.png"):
        pass
    assert info.value.filename == str(tmp_path / "no" / "x.png")


def test_a_signal_during_the_commit_waits_for_it(tmp_path):
    # SIGTERM sent while the renames run is held back until they are all done,
    # and dropped if the command line stops listening there (then=...).
    seen = []
    with interrupts.handling(), Outputs() as out:
        for name in ("a", "b"):
            with out.open(tmp_path / name) as f:
                f.write(name.encode())

        def then():
            os.kill(os.getpid(), signal.SIGTERM)  # arrives, but is held
            seen.append(sorted(p.name for p in tmp_path.iterdir()))
            interrupts.ignore_from_now()

        out.commit(then=then)
    assert seen == [["a", "b"]]
    assert names(tmp_path) == ["a", "b"]
