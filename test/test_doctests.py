"""The examples in the docstrings run and print what they say.

The science core documents itself with short examples (``>>> to_physical(...)``); this
test runs every one of them in the layers that do not need a ROS graph (everything but
``nodes/``), so a docstring cannot drift from the code. Exact output, as written in the
docstring (``doctest`` compares text; the examples round where a float would be fragile).
"""
from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "gear_twin"


def _modules_with_examples() -> list[str]:
    out = []
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        if "nodes" in rel.parts or rel.name == "__main__":
            continue
        if ">>>" in path.read_text():
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out.append(".".join(parts))
    return out


MODULES = _modules_with_examples()


def test_the_core_has_examples():
    """The doctest run below is not vacuous: the core modules carry examples."""
    assert len(MODULES) >= 15, MODULES
    assert {"gear_twin.units", "gear_twin.core.flank.physical",
            "gear_twin.config.loader"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    tests = [t for t in finder.find(module) if t.examples]
    assert tests, f"{name}: '>>>' in the source but no doctest found"
    for t in tests:
        runner.run(t)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
