"""The teaching notebooks run from top to bottom, and are committed small and clean.

Each ``notebooks/*.ipynb`` is executed in a fresh ``python3`` kernel with the
notebooks folder as its working directory (so ``Path("..") / "scenes"`` works),
as a student would run it, and any cell error fails the test. Skipped when the
``notebooks`` extra (nbclient, nbformat, ipykernel, matplotlib) is not installed.

The committed files hold no outputs: the notebooks are the source, their pictures
are made when they run. That keeps every file well under 1 MiB and the diffs
readable; ``test_committed_clean`` holds them to it.

The notebooks teach the public API as it is meant to be used (issue 12): what goes
into ``cast_rays`` and ``raytracer.integrator.shading`` is never transposed on the way, since
both use the component-major layout; ``test_no_transpose_into_the_api`` reads the
code cells for it.
"""

import ast
import json
from pathlib import Path

import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("*.ipynb"))
IDS = [p.stem for p in PATHS]

MAX_BYTES = 1 << 20  # issue 7: under 1 MiB each
# Against a hung kernel only, far above any cell's time (each notebook runs in
# seconds); how fast they run is not asserted here: tests never assert timings.
CELL_TIMEOUT = 600  # seconds per cell


def test_notebooks_exist():
    assert len(PATHS) >= 5, f"expected the five teaching notebooks in {NOTEBOOKS}"


@pytest.mark.parametrize("path", PATHS, ids=IDS)
def test_committed_clean(path):
    # Plain JSON, so that this runs without the notebooks extra too.
    assert path.stat().st_size < MAX_BYTES, f"{path.name} is {path.stat().st_size} bytes"
    nb = json.loads(path.read_text(encoding="utf-8"))
    assert nb["nbformat"] == 4
    assert nb["metadata"]["kernelspec"]["name"] == "python3"
    for number, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        assert not cell["outputs"], f"{path.name}: cell {number} has stored outputs; clear them"
        assert cell["execution_count"] is None, f"{path.name}: cell {number} has a count"


# Calls whose arguments must arrive in the API's own layout (read as written: an argument
# re-laid out into a variable first is not seen), and what would re-layout them.
SHADING = {
    "ambient",
    "lambert",
    "specular_color",
    "mirror_direction",
    "highlight",
    "specular",
    "phong",
}
RELAYOUT = {"T", "transpose", "moveaxis", "swapaxes", "rollaxis"}


def _api_call(node):
    """``cast_rays`` (``cast_rays``, ``rt.cast_rays``) or a term of ``[rt.]shading``."""
    func = node.func
    if isinstance(func, ast.Name):
        return func.id == "cast_rays"
    if not isinstance(func, ast.Attribute):
        return False
    if func.attr == "cast_rays":
        return True
    owner = func.value
    named = owner.id if isinstance(owner, ast.Name) else getattr(owner, "attr", None)
    return func.attr in SHADING and named == "shading"


def _relayouts(node):
    """Names of the transposes anywhere inside an expression."""
    for sub in ast.walk(node):
        if isinstance(sub, ast.Attribute) and sub.attr in RELAYOUT:
            yield sub.attr


@pytest.mark.parametrize("path", PATHS, ids=IDS)
def test_no_transpose_into_the_api(path):
    nb = json.loads(path.read_text(encoding="utf-8"))
    for number, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        source = "".join(cell["source"])
        # IPython magics are not Python.
        code = "\n".join(
            "" if line.lstrip().startswith("%") else line for line in source.split("\n")
        )
        for node in ast.walk(ast.parse(code)):
            if isinstance(node, ast.Call) and _api_call(node):
                for arg in [*node.args, *(k.value for k in node.keywords)]:
                    found = sorted(set(_relayouts(arg)))
                    into = ast.unparse(node.func)
                    assert not found, (
                        f"{path.name}: cell {number}, line {arg.lineno}: {ast.unparse(arg)} "
                        f"is re-laid out ({', '.join(found)}) on its way into {into}"
                    )


@pytest.mark.slow
@pytest.mark.parametrize("path", PATHS, ids=IDS)
def test_notebook_runs(path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("matplotlib")
    # The kernel inherits the environment: never let a test run rewrite the README figure,
    # and keep matplotlib off any display.
    monkeypatch.delenv("RAYTRACER_WRITE_FIGURES", raising=False)
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    # jupyter_core warns about its coming platformdirs switch unless told which to use.
    monkeypatch.setenv("JUPYTER_PLATFORM_DIRS", "1")

    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb,
        timeout=CELL_TIMEOUT,
        kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOKS)}},
    )
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as error:
        pytest.fail(f"{path.name} failed:\n{error}", pytrace=False)
    errors = [
        output
        for cell in nb.cells
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == "error"
    ]
    assert not errors, f"{path.name}: {errors[0].ename}: {errors[0].evalue}"
    # Warnings reach the notebook as text on stderr: a notebook runs without any.
    stderr = [
        output.text
        for cell in nb.cells
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == "stream" and output.name == "stderr"
    ]
    assert not stderr, f"{path.name} wrote to stderr:\n{stderr[0]}"
