"""Modification options shared by ``gear-twin ltca`` and ``gear-twin tvms`` (not a command).

One of three ways (default: unmodified), exactly the options of ``gear-twin tca``:

* ``--a A --b B``: the paper's coefficients (a in 1/mm, b in 1/axial unit of the config);
* ``--tip-relief-um R --crown-um C``: physical amounts (converted with
  :func:`gear_twin.core.flank.modification.from_physical`);
* ``--scheme NAME``: a Table 3 scheme of the config (``scheme1`` .. ``scheme4``) or
  ``unmodified``.

The resolution (mutual exclusion, ranges, undercut limits, one-line errors naming the
option) is the TCA command's :func:`gear_twin.cli.commands.tca.resolve_modification`, reused
here so that every command reads a modification the same way.
"""
from __future__ import annotations

import argparse
import math

from gear_twin.errors import GearTwinError


def add_modification_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --a/--b, --tip-relief-um/--crown-um and --scheme to ``parser``."""
    g = parser.add_argument_group("modification (one way; default unmodified)")
    g.add_argument("--a", type=float, default=None, metavar="A",
                   help="profile coefficient a of Eq. 24 (1/mm), >= 0")
    g.add_argument("--b", type=float, default=None, metavar="B",
                   help="axial coefficient b of Eq. 27 (1/axial_length_unit), >= 0")
    g.add_argument("--tip-relief-um", type=float, default=None, metavar="R",
                   help="tip relief at the end of the path of contact (um of normal "
                        "deviation)")
    g.add_argument("--crown-um", type=float, default=None, metavar="C",
                   help="crown at the pinion face ends relative to mid-face (um)")
    g.add_argument("--scheme", default=None, metavar="NAME",
                   help="a scheme of the config (Table 3: scheme1..scheme4, or unmodified)")


def resolve_modification(args: argparse.Namespace, cfg, geo):
    """(Modification, source label) from the options (see the module docstring)."""
    from gear_twin.cli.commands.tca import resolve_modification as _resolve
    return _resolve(args, cfg, geo)


def positive_number(option: str, value, hi: float | None = None, unit: str = "") -> float:
    """``value`` as a finite number > 0 (and <= hi), else GearTwinError naming ``option``."""
    u = f" {unit}" if unit else ""
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GearTwinError(f"{option} = {value!r}: must be a finite number{u}")
    if value <= 0 or (hi is not None and value > hi):
        rng = f"in (0, {hi:g}]" if hi is not None else "> 0"
        raise GearTwinError(f"{option} = {value:g}: must be {rng}{u}")
    return float(value)


def integer_in(option: str, value, default: int, lo: int, hi: int) -> int:
    """``value`` (or ``default`` if None) as an int in [lo, hi], else GearTwinError."""
    if value is None:
        return int(default)
    if not lo <= value <= hi:
        raise GearTwinError(f"{option} = {value}: must be in [{lo}, {hi}]")
    return int(value)


def number_list(option: str, text: str) -> list[float]:
    """``a,b,c`` or ``start:stop:step`` (stop included) as positive numbers (at most 1000):
    :func:`gear_twin.cli.commands._opt_args.parse_list` plus the positivity check."""
    from gear_twin.cli.commands._opt_args import parse_list

    vals = parse_list(text, option, max_values=1000)
    for v in vals:
        if v <= 0:
            raise GearTwinError(f"{option} = {text!r}: every value must be > 0 "
                                f"(got {v:g})")
    return vals
