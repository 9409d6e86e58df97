"""Constants of a module read from its source text, without importing the module.

The command modules define their options (choices, defaults, help texts) from constants
of the core — the run-up's default speeds, the rig's scenarios, the GA's objectives. The
core modules that define them import numpy and scipy (0.6-0.7 s of CPU), which
``gear-twin --help`` and ``gear-twin <command> --help`` must not pay. So the option
definitions read such a constant from the defining module's source with :mod:`ast`:
one definition stays in the core, and ``test/test_front_door.py`` checks that each value
read here equals the imported one.

>>> source_constant("gear_twin.core.rig.scenario", "SCENARIOS")[0]
'lte-experiment'
>>> "rms" in source_keys("gear_twin.core.optimize.pareto", "OBJECTIVES")
True
"""
from __future__ import annotations

import ast
import functools
import importlib.util
from pathlib import Path


@functools.lru_cache(maxsize=None)
def _assignments(module: str) -> dict[str, ast.expr]:
    """Top-level ``NAME = value`` / ``NAME: type = value`` of ``module`` (not imported;
    its parent packages are, and theirs ``__init__`` files are empty)."""
    spec = importlib.util.find_spec(module)
    if spec is None or not spec.origin:
        raise LookupError(f"module {module} not found")
    tree = ast.parse(Path(spec.origin).read_text(encoding="utf-8"), spec.origin)
    out: dict[str, ast.expr] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and node.value is not None:
            for target in node.targets:
                if isinstance(target, ast.Name):
                    out[target.id] = node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None \
                and isinstance(node.target, ast.Name):
            out[node.target.id] = node.value
    return out


def _value(module: str, name: str) -> ast.expr:
    try:
        return _assignments(module)[name]
    except KeyError:
        raise LookupError(f"{module} assigns no top-level {name}") from None


def source_constant(module: str, name: str):
    """The literal value (numbers, strings, tuples, lists, dicts of them) assigned to
    ``name`` at the top level of ``module``; ValueError if it is not a literal."""
    return ast.literal_eval(_value(module, name))


def source_keys(module: str, name: str) -> tuple:
    """The literal keys, in order, of the dict assigned to ``name`` in ``module`` (its
    values may be anything: functions, names)."""
    node = _value(module, name)
    if not isinstance(node, ast.Dict) or any(k is None for k in node.keys):
        raise ValueError(f"{module}.{name} is not a dict display")
    return tuple(ast.literal_eval(k) for k in node.keys)
