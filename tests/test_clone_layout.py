"""A user's script beside a clone in a folder named ``wbc`` imports the installed package.

With the package at the repository's root (``wbc/wbc/__init__.py``), the
clone's folder ``wbc`` (no ``__init__.py``) was taken as a namespace package
ahead of the editable install, and ``import wbc`` gave an empty module: the
README's compose snippet failed with ``module 'wbc' has no attribute
'panda'``. The package lives under ``src/`` so that the clone's root is never
importable as ``wbc``; this runs the snippet's first lines from a script next
to a folder laid out like a clone, in a fresh interpreter.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import wbc

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_lives_under_src_and_the_root_is_not_a_package():
    assert (ROOT / "src" / "wbc" / "__init__.py").is_file()
    assert not (ROOT / "wbc").exists()
    assert not (ROOT / "__init__.py").exists()


def test_a_script_beside_a_clone_named_wbc_gets_the_installed_package(tmp_path):
    clone = tmp_path / "wbc"  # what `git clone ... wbc` leaves: the root, its src/, tests/, README
    (clone / "src" / "wbc").mkdir(parents=True)
    (clone / "tests").mkdir()
    (clone / "README.md").write_text("wbc\n")
    script = tmp_path / "compose.py"
    script.write_text(
        "import wbc\n"
        "robot = wbc.panda()\n"
        "stack = wbc.Stack(robot)\n"
        "print(wbc.__file__)\n"
    )
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                          check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    assert Path(done.stdout.strip().splitlines()[-1]).resolve() == Path(wbc.__file__).resolve()
