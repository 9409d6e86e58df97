"""A config with one section varied in code: :func:`dataclasses.replace`, checked again.

The core varies a loaded config (the uncertainty study's damping and tilt stiffness, the
duty cycle's TVMS fit loads, the verification's FE compliance, the plant's model
settings) without reading YAML: :func:`with_section` replaces fields of one frozen
section and the section in the :class:`~gear_twin.config.schema.Config`, then checks the
replaced fields with the loader's rules on their SI values (the same one-line
:class:`~gear_twin.errors.ConfigError` naming the dotted key). ``cfg.raw`` stays the
mapping as read: it records the file, not the variation.

>>> from gear_twin.config.loader import load_config
>>> cfg = with_section(load_config(), "dynamics", mesh_damping_ratio=0.05)
>>> cfg.dynamics.mesh_damping_ratio
0.05
>>> with_section(cfg, "supports", damping_ratio=2.0)
Traceback (most recent call last):
...
gear_twin.errors.ConfigError: supports.damping_ratio = 2.0: must be in [0, 1]
"""
from __future__ import annotations

import dataclasses
from typing import Any
from collections.abc import Callable

from gear_twin.config.checks import Checker
from gear_twin.config.loader import (DAMPING_RATIO_RANGE, HELIX_PROJECTIONS,
                                     SUPPORT_STIFFNESSES, checked_fit_loads)
from gear_twin.config.schema import Config
from gear_twin.errors import ConfigError


def _supports(c: Checker, s) -> None:
    for field, key, hi, unit in SUPPORT_STIFFNESSES:
        for i, v in enumerate(getattr(s, field)):
            c.number(key, 0.0, hi, unit, True, value=v, key_suffix=f"[{i}]")
    c.number("damping_ratio", *DAMPING_RATIO_RANGE, value=s.damping_ratio)


def _dynamics(c: Checker, d) -> None:
    c.number("mesh_damping_ratio", *DAMPING_RATIO_RANGE, value=d.mesh_damping_ratio)
    Checker({"helix_projection": d.helix_projection}, c.prefix).choice(
        "helix_projection", HELIX_PROJECTIONS)


def _ltca(c: Checker, t) -> None:
    loads = checked_fit_loads(c, t.fit_loads)
    if list(loads) != sorted(loads):
        c.fail("fit_loads_Nm", list(loads), "must be in increasing order")


def _fe(c: Checker, f) -> None:
    Checker({"compliance": f.compliance}, "ltca").choice("compliance", ("slice", "fe"))


#: config field -> (YAML section named in the messages, the checks of its fields)
CHECKS: dict[str, tuple[str, Callable[[Checker, Any], None]]] = {
    "supports": ("supports", _supports), "dynamics": ("dynamics", _dynamics),
    "ltca": ("ltca", _ltca), "fe": ("fe_mesh", _fe)}


def with_section(cfg: Config, section: str, **changes) -> Config:
    """``cfg`` with the fields ``changes`` (SI values, the dataclass's names) of its
    ``section`` (``supports``, ``dynamics``, ``ltca``, ``fe``) replaced and checked."""
    if section not in CHECKS:
        raise ConfigError(f"section = {section!r}: not variable in code; one of "
                          f"{', '.join(CHECKS)}")
    new = dataclasses.replace(getattr(cfg, section), **changes)
    name, check = CHECKS[section]
    check(Checker({}, name), new)
    return dataclasses.replace(cfg, **{section: new})
