"""The deliberate bugs of ``benchmarks/mutations.py`` still find their lines.

Each mutation replaces one exact line; when the code it targets is rewritten,
the script reports an ``error`` row only when it is run (it takes minutes and
is not part of this suite). This checks, in milliseconds, that every
mutation's text occurs exactly once in its file, so a rewrite that moves a
target fails here and the mutation is updated with it.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _mutations():
    spec = importlib.util.spec_from_file_location("wbc_mutations", ROOT / "benchmarks" / "mutations.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module.MUTATIONS


@pytest.mark.parametrize("mutation", _mutations(), ids=lambda m: m.name)
def test_each_mutation_targets_one_line_that_exists(mutation):
    text = (ROOT / "src" / mutation.file).read_text()
    assert text.count(mutation.old) == 1, f"{mutation.name}: its text occurs {text.count(mutation.old)} times in {mutation.file}"
    assert mutation.new != mutation.old
