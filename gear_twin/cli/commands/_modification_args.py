"""Modification options shared by ``gear-twin ltca`` and ``gear-twin tvms`` (not a command).

One of three ways (default: unmodified), exactly the options of ``gear-twin tca``:

* ``--a A --b B``: the paper's coefficients (a in 1/mm, b in 1/axial unit of the config);
* ``--tip-relief-um R --crown-um C``: physical amounts (converted with
  :func:`gear_twin.core.flank.physical.from_physical`);
* ``--scheme NAME``: a Table 3 scheme of the config (``scheme1`` .. ``scheme4``) or
  ``unmodified``.

:func:`resolve_modification` does the resolution (mutual exclusion, ranges, undercut
limits, one-line errors naming the option), so that every command reads a modification
the same way.
"""
from __future__ import annotations

import argparse
import math

from gear_twin.cli.commands._opt_args import parse_list
from gear_twin.core.flank.modification import A_MAX, Modification
from gear_twin.core.flank.physical import from_physical, max_b
from gear_twin.core.flank.deviation import a_limit
from gear_twin.units import from_um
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


def _number(name: str, value, lo: float = 0.0, hi: float | None = None,
            unit: str = "") -> float:
    u = f" {unit}" if unit else ""
    if value is None:
        return 0.0
    if not math.isfinite(value):
        raise GearTwinError(f"{name} = {value!r}: must be finite")
    if value < lo or (hi is not None and value > hi):
        rng = f"in [{lo:g}, {hi:g}]" if hi is not None else f">= {lo:g}"
        raise GearTwinError(f"{name} = {value:g}: must be {rng}{u}")
    return float(value)


def bounded_integer(name: str, value, default: int, lo: int, hi: int) -> int:
    if value is None:
        return default
    if not lo <= value <= hi:
        raise GearTwinError(f"{name} = {value}: must be in [{lo}, {hi}]")
    return int(value)


def resolve_modification(args: argparse.Namespace, cfg, geo):
    """(Modification, source label) from the mutually exclusive option groups."""

    coeff = args.a is not None or args.b is not None
    phys = args.tip_relief_um is not None or args.crown_um is not None
    if sum((coeff, phys, args.scheme is not None)) > 1:
        given = [o for o, on in (("--a/--b", coeff), ("--tip-relief-um/--crown-um", phys),
                                 (f"--scheme {args.scheme}", args.scheme is not None)) if on]
        raise GearTwinError(f"{' and '.join(given)}: give the modification one way only")
    unit = cfg.modification.axial_length_unit
    if args.scheme is not None:
        names = [s.name for s in cfg.schemes] + ["unmodified"]
        if args.scheme not in names:
            raise GearTwinError(f"--scheme = {args.scheme!r}: not defined; known: "
                                f"{', '.join(names)}")
        return Modification.from_scheme(cfg.scheme(args.scheme)), f"scheme {args.scheme}"
    if phys:
        r = _number("--tip-relief-um", args.tip_relief_um, unit="um")
        c = _number("--crown-um", args.crown_um, unit="um")
        try:
            return from_physical(from_um(r), from_um(c), geo, cfg.modification), "physical"
        except GearTwinError as exc:
            text = str(exc)
            option = "--crown-um" if text.startswith("crown") else "--tip-relief-um"
            value = c if option == "--crown-um" else r
            raise GearTwinError(f"{option} = {value:g}: {text.split(': ', 1)[-1]}") from None
    a = _number("--a", args.a, 0.0, A_MAX, "(1/mm)")
    b = _number("--b", args.b, 0.0, None, f"(1/{unit})")
    if a > a_limit(geo):
        raise GearTwinError(f"--a = {a:g}: the parabolic rack undercuts the active profile "
                            f"of this pinion above a = {a_limit(geo):.4g} (1/mm)")
    if b > max_b(geo, cfg.modification):
        raise GearTwinError(f"--b = {b:g}: must be <= {max_b(geo, cfg.modification):.4g} "
                            f"(1/{unit}; beyond, Eq. 31 has no real root on this face or the "
                            f"crown exceeds 2 mm)")
    return Modification(a, b), "coefficients"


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

    vals = parse_list(text, option, max_values=1000)
    for v in vals:
        if v <= 0:
            raise GearTwinError(f"{option} = {text!r}: every value must be > 0 "
                                f"(got {v:g})")
    return vals
