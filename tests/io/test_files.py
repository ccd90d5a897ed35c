"""Reading the files a scene names: raytracer.io.files (issue 18 items 3 and 8, issue 16 item 7)."""

import os
import stat

import pytest

from raytracer.core.errors import Location, SceneError
from raytracer.io.files import FileAccess, describe_kind, read_regular
from raytracer.scene import load_scene, parse_scene

AT = Location("s.scd", 3, 14)


@pytest.fixture
def tree(tmp_path):
    """scenes/ (the scene's folder), inc1/ and inc2/ (include paths), outside/."""
    for name in ("scenes", "inc1", "inc2", "outside"):
        (tmp_path / name).mkdir()
    (tmp_path / "inc1" / "a.obj").write_text("inc1")
    (tmp_path / "inc2" / "a.obj").write_text("inc2")
    (tmp_path / "inc2" / "b.obj").write_text("inc2")
    (tmp_path / "outside" / "secret.obj").write_text("secret")
    return tmp_path


def access(tree, **options):
    return FileAccess(tree / "scenes", (tree / "inc1", tree / "inc2"), **options)


# --------------------------------------------------------------------------------------
# Search order (issue 16 item 7)


def test_names_resolve_against_the_scene_folder_first(tree):
    (tree / "scenes" / "a.obj").write_text("scene")
    assert access(tree).resolve("a.obj", AT) == tree / "scenes" / "a.obj"


def test_then_each_include_path_in_order(tree):
    files = access(tree)
    assert files.resolve("a.obj", AT) == tree / "inc1" / "a.obj"
    assert files.resolve("b.obj", AT) == tree / "inc2" / "b.obj"
    assert files.inputs == [tree / "inc1" / "a.obj", tree / "inc2" / "b.obj"]


def test_a_name_found_nowhere_lists_the_folders_tried(tree):
    with pytest.raises(SceneError) as info:
        access(tree).resolve("c.obj", AT, what="mesh file")
    assert info.value.where == AT
    assert info.value.message == (
        f"mesh file 'c.obj' not found; looked in {tree / 'scenes'} (the scene's folder), "
        f"{tree / 'inc1'} (--include-path), {tree / 'inc2'} (--include-path)"
    )


def test_the_working_directory_is_not_looked_in(tree, monkeypatch):
    monkeypatch.chdir(tree / "outside")
    with pytest.raises(SceneError, match="not found"):
        FileAccess(tree / "scenes").resolve("secret.obj", AT)


def test_subfolders_and_absolute_names_work_without_safe(tree):
    (tree / "scenes" / "meshes").mkdir()
    (tree / "scenes" / "meshes" / "m.obj").write_text("m")
    files = access(tree)
    assert files.resolve("meshes/m.obj", AT) == tree / "scenes" / "meshes" / "m.obj"
    secret = tree / "outside" / "secret.obj"
    assert files.resolve(str(secret), AT) == secret
    assert files.resolve("../outside/secret.obj", AT) == tree / "scenes/../outside/secret.obj"


# --------------------------------------------------------------------------------------
# Only regular files, of bounded size


@pytest.mark.parametrize(
    ("make", "kind"),
    [
        (os.mkfifo, "a named pipe (FIFO)"),
        (os.mkdir, "a folder"),
    ],
)
def test_only_regular_files_are_accepted(tree, make, kind):
    make(tree / "scenes" / "odd.obj")
    with pytest.raises(SceneError) as info:
        access(tree).resolve("odd.obj", AT, what="mesh file")
    assert info.value.where == AT
    assert f"mesh file 'odd.obj' ({tree / 'scenes' / 'odd.obj'}) is {kind}" in info.value.message


def test_devices_are_refused(tree):
    with pytest.raises(SceneError, match="'/dev/null' is a character device; only regular"):
        access(tree).resolve("/dev/null", AT)


def test_a_file_beyond_the_limit_is_refused_by_its_size(tree):
    with open(tree / "scenes" / "big.obj", "wb") as f:
        f.truncate(5000)  # sparse: its size, not its contents, is what counts
    with pytest.raises(SceneError, match=r"'big\.obj' is too large: 4\.88 KiB, and the limit"):
        FileAccess(tree / "scenes", limit=4096).resolve("big.obj", AT)


def test_read_regular_reads_a_file(tmp_path):
    (tmp_path / "f").write_bytes(b"abc")
    assert read_regular(tmp_path / "f", limit=3) == b"abc"


def test_read_regular_never_blocks_on_a_fifo(tmp_path):
    os.mkfifo(tmp_path / "p")  # opening it for reading would wait for a writer forever
    with pytest.raises(SceneError, match="it is a named pipe"):
        read_regular(tmp_path / "p", limit=100, what="scene file")


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_read_regular_never_reads_a_device(device):
    if not os.path.exists(device):
        pytest.skip(f"no {device}")
    with pytest.raises(SceneError, match=f"cannot read mesh file '{device}': it is a character"):
        read_regular(device, limit=100, what="mesh file", where=AT)


def test_read_regular_refuses_a_large_file_and_names_it(tmp_path):
    (tmp_path / "f").write_bytes(b"x" * 11)
    with pytest.raises(SceneError) as info:
        read_regular(tmp_path / "f", limit=10, what="scene file", shown="f", where=AT)
    assert info.value.where == AT
    assert info.value.message.startswith("scene file 'f' is too large: 11 bytes")


def test_read_regular_reports_a_missing_file(tmp_path):
    with pytest.raises(SceneError, match=r"cannot read scene file '.*nope': No such file"):
        read_regular(tmp_path / "nope", limit=10, what="scene file")


def test_describe_kind():
    assert describe_kind(stat.S_IFIFO) == "a named pipe (FIFO)"
    assert describe_kind(stat.S_IFSOCK) == "a socket"
    assert describe_kind(stat.S_IFBLK) == "a block device"


# --------------------------------------------------------------------------------------
# --safe (issue 18 item 8)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("/etc/passwd", "is an absolute path"),
        ("../outside/secret.obj", "goes up a folder with '..'"),
        ("sub/../../outside/secret.obj", "goes up a folder with '..'"),
    ],
)
def test_safe_refuses_absolute_names_and_dot_dot(tree, name, message):
    with pytest.raises(SceneError, match=f"--safe: mesh file '{name}' {message}") as info:
        access(tree, safe=True).resolve(name, AT, what="mesh file")
    assert info.value.where == AT


def test_safe_refuses_a_link_out_of_the_allowed_folders(tree):
    (tree / "scenes" / "link.obj").symlink_to(tree / "outside" / "secret.obj")
    with pytest.raises(SceneError, match=r"leads out of .* through a symbolic link"):
        access(tree, safe=True).resolve("link.obj", AT)
    # A link that stays inside a folder it is found in is fine.
    (tree / "inc1" / "same.obj").symlink_to(tree / "inc1" / "a.obj")
    assert access(tree, safe=True).resolve("same.obj", AT) == tree / "inc1" / "same.obj"


def test_safe_reads_the_scene_folder_and_the_include_paths(tree):
    (tree / "scenes" / "sub").mkdir()
    (tree / "scenes" / "sub" / "m.obj").write_text("m")
    files = access(tree, safe=True)
    assert files.resolve("sub/m.obj", AT) == tree / "scenes" / "sub" / "m.obj"
    assert files.resolve("b.obj", AT) == tree / "inc2" / "b.obj"


def test_an_include_of_etc_passwd_is_refused_before_it_is_opened(tree):
    text = '(Material m (color 1 1 1))\n(Include x "/etc/passwd" (material m))\n(G g)(Render g)'
    path = tree / "scenes" / "s.scd"
    path.write_text(text)
    with pytest.raises(SceneError, match="--safe: mesh file '/etc/passwd' is an absolute path"):
        load_scene(path, safe=True)


def test_the_scene_records_its_inputs(tree):
    (tree / "inc1" / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    text = '(Material m (color 1 1 1))\n(Include x "m.obj" (material m))\n(G g)(Render g)'
    scene = parse_scene(text, path=tree / "scenes" / "s.scd", include_path=[tree / "inc1"])
    assert scene.inputs == (tree / "inc1" / "m.obj",)
    assert scene.definitions["x"].path == tree / "inc1" / "m.obj"
