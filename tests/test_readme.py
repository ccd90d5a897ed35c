"""The README's Python example runs as written, and its links stay inside the repository."""

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_the_python_example_runs_as_written(monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.DOTALL)
    assert blocks, "the README shows no Python example"
    monkeypatch.chdir(ROOT)  # its paths are relative to the repository
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {"help": lambda *_: None})


PAGES = sorted(name for name in os.listdir(ROOT / "docs") if name.endswith(".md"))


@pytest.mark.parametrize("page", ["README.md", *PAGES])
def test_relative_links_resolve_inside_the_repository(page):
    path = ROOT / page if page == "README.md" else ROOT / "docs" / page
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text()):
        if re.match(r"[a-z]+://", target):
            continue
        resolved = (path.parent / target).resolve()
        assert resolved.is_relative_to(ROOT), f"{page} links outside the repository: {target}"
        assert resolved.exists(), f"{page} links to a missing file: {target}"
