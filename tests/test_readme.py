"""The README's code runs as printed, says what it prints, and its links and the docs' links resolve."""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(encoding="utf-8"), flags=re.DOTALL)


def test_the_readme_blocks_run_in_order_and_print_what_it_says(tmp_path, monkeypatch):
    blocks = python_blocks(README)
    assert len(blocks) >= 2, "the README's compose program and its step example"
    monkeypatch.chdir(tmp_path)  # nothing the blocks write lands in the repository
    namespace: dict[str, object] = {"__name__": "__readme__"}
    outputs = []
    for block in blocks:
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(block, str(README), "exec"), namespace)  # noqa: S102 - the README's own code
        outputs.append(out.getvalue())
    # The compose program fits in about ten lines, and prints what the README says it prints.
    assert len([line for line in blocks[0].splitlines() if line.strip()]) <= 12
    claimed = re.search(r"It prints `([^`]+)`", README.read_text(encoding="utf-8"))
    assert claimed is not None, "the README quotes the compose program's output"
    assert outputs[0].strip() == claimed.group(1)
    assert outputs[1].startswith("Rung.QP "), outputs[1]
    legged = re.search(r"It prints `(QPController [^`]+)`", README.read_text(encoding="utf-8"))
    assert legged is not None, "the README quotes the legged block's output"
    assert outputs[2].strip() == legged.group(1)


def test_the_quick_start_names_the_ci_command():
    text = README.read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    test_command = re.search(r"pip install -e (\"\.\[[^\]]+\]\") && (\.venv/bin/python -m pytest .*)", text)
    assert test_command is not None, "the README's quick start gives the test command"
    assert f"pip install -e {test_command.group(1)}" in ci, "CI installs the extras the README names"
    runs = test_command.group(2).split(" && ")
    assert len(runs) == 2, runs
    ci_lines = [line.strip() for line in ci.splitlines()]
    for run in runs:
        assert run in ci_lines, f"CI runs the README's {run!r}"
    # Every test runs in one of the two: the second takes exactly what the first leaves out.
    assert runs[0].endswith('-m "not realtime"')
    assert runs[1].endswith("-m realtime")


def test_import_wbc_gives_the_robots():
    done = subprocess.run(
        [sys.executable, "-c", "import wbc; r = wbc.robots.panda(); s = wbc.panda(); print(r.nv, s.nv)"],
        capture_output=True, text=True, check=True, timeout=120,
    )
    assert done.stdout.split() == ["7", "7"]


@pytest.mark.parametrize("page", [README, *DOCS], ids=lambda p: p.name)
def test_relative_links_resolve(page):
    text = page.read_text(encoding="utf-8")
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#", 1)[0]).resolve()
        if not path.exists():
            broken.append(target)
    assert not broken, f"{page.name}: links to missing files: {broken}"
