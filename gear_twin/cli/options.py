"""The command-line options shared by several ``gear-twin`` commands (one definition each).

* **Modification** (``tca``, ``ltca``, ``tvms``, ``dynamics``), one of three ways (default:
  unmodified): ``--a A --b B`` (the paper's coefficients, a in 1/mm, b in 1/axial unit of
  the config), ``--tip-relief-um R --crown-um C`` (physical amounts, converted with
  :func:`gear_twin.core.flank.physical.from_physical`) or ``--scheme NAME`` (a Table 3
  scheme of the config, or ``unmodified``); :func:`resolve_modification` checks them
  (mutual exclusion, ranges, undercut and Eq. 31 limits) with one-line errors naming the
  option.
* **Working conditions** (``optimize``, ``schemes``): ``--loads 100:400:50``
  (start:stop:step, stop included) or ``100,150,400``; ``--speeds-rpm 5000`` or
  ``3000,5000``; ``--weights 1,2,1,…`` (one per load × speed, load-major).
* **GA** ``--pop/--generations/--seed``; **back end** ``--workers N`` (process pool,
  default all cores; 1 = serial in-process) or ``--scheduler tcp://HOST:PORT`` (Dask);
  **stiffness** ``--stiffness ltca`` (default, the LTCA-based TVMS) or ``synthetic``
  (closed-form stand-in, quick trials only).
* Bounded numbers and integers (:func:`positive_number`, :func:`integer_in`) and number
  lists (:func:`parse_list`, :func:`number_list`).

The science core's errors carry the quantity they are about as fields (``key``
``population``, ``value`` 1, ``reason`` ``must be >= 2``); :func:`as_option_error` names
the option of this command line for the key (:data:`QUANTITY_OPTIONS`:
``--pop 1: must be >= 2``) with :meth:`~gear_twin.errors.GearTwinError.renamed`; the
dispatcher (:mod:`gear_twin.cli.main`) does so for every command, with the quantities
whose option the command has (:func:`quantity_options`). No message text is parsed.
"""
from __future__ import annotations

import argparse
import math
import os
from dataclasses import replace
from typing import TYPE_CHECKING
from collections.abc import Mapping

from gear_twin.cli.checks import ga_settings, workers_option
from gear_twin.core.flank import Modification, PhysicalModification
from gear_twin.errors import GearTwinError
from gear_twin.limits import A_MAX
from gear_twin.units import from_um

if TYPE_CHECKING:
    from gear_twin.core import GearPair
    from gear_twin.core.optimize import Condition, EvaluationContext, Evaluator, Verifier

#: quantity named by a core error -> the command-line option that sets it
QUANTITY_OPTIONS: dict[str, str] = {
    "population": "--pop", "generations": "--generations", "seed": "--seed",
    "workers": "--workers", "scheduler": "--scheduler",
    "loads": "--loads", "speeds_rpm": "--speeds-rpm", "weights": "--weights",
    "objectives": "--objectives",
}
#: the options this command line prints as ``--option = value`` (the others, as it always
#: has, ``--option value``)
EQUALS_STYLE = frozenset({"--weights"})
#: the core's keys of the (a, b) limits and of the physical amounts -> their options
MODIFICATION_OPTIONS: dict[str, str] = {"a": "--a", "b": "--b",
                                        "tip relief": "--tip-relief-um", "crown": "--crown-um"}
#: a range start:stop:step closer than this (relative to the step) to a whole number of
#: steps includes the stop value (100:400:50 gives 400 despite rounding)
RANGE_STOP_TOL = 1e-9


# =========================================================================== core errors
def as_option_error(exc: GearTwinError,
                    names: Mapping[str, str] = QUANTITY_OPTIONS) -> GearTwinError:
    """``exc`` naming the option of its ``key`` (``names``): ``population = 1: …`` ->
    ``--pop 1: …`` (``--weights = …``: :data:`EQUALS_STYLE`), ``weights: …`` ->
    ``--weights: …``, ``loads contains 0: …`` -> ``--loads contains 0: …``; an error
    without a key, or with one the command has no option for, unchanged."""
    option = names.get(exc.key) if exc.key is not None else None
    if option is None:
        return exc
    sep = exc.sep
    if sep == " = " and option not in EQUALS_STYLE:
        sep = " "
    return exc.renamed(option, sep=sep)


def quantity_options(args: argparse.Namespace) -> dict[str, str]:
    """The entries of :data:`QUANTITY_OPTIONS` whose option the command of ``args`` has
    (``--speeds-rpm`` is ``args.speeds_rpm``)."""
    return {q: o for q, o in QUANTITY_OPTIONS.items()
            if hasattr(args, o.lstrip("-").replace("-", "_"))}


# =========================================================================== numbers
def parse_list(text: str, option: str, max_values: int = 10000) -> list[float]:
    """``a:b:s`` (inclusive range) or comma-separated finite numbers (at most
    ``max_values``); errors name ``option``."""
    s = str(text).strip()
    try:
        if ":" in s:
            parts = [float(p) for p in s.split(":")]
            if len(parts) != 3:
                raise ValueError
            if not all(math.isfinite(p) for p in parts):
                raise GearTwinError("start, stop and step must be finite", key=option,
                                    value=text, shown=repr(text), sep=" ")
            a, b, st = parts
            if st <= 0 or b < a:
                raise GearTwinError("needs start:stop:step with step > 0 and stop >= start",
                                    key=option, value=text, shown=repr(text), sep=" ")
            n = int(math.floor((b - a) / st + RANGE_STOP_TOL)) + 1
            if n > max_values:
                raise GearTwinError(f"more than {max_values} values", key=option,
                                    value=text, shown=repr(text), sep=" ")
            return [a + i * st for i in range(n)]
        vals = [float(p) for p in s.split(",") if p.strip()]
        if not vals:
            raise ValueError
        bad = [v for v in vals if not math.isfinite(v)]
        if bad:
            raise GearTwinError(f"{bad[0]:g} is not a finite number", key=option,
                                value=text, shown=repr(text), sep=" ")
        return vals
    except ValueError:
        raise GearTwinError("expected numbers like 100:400:50 or 100,250,400", key=option,
                            value=text, shown=repr(text), sep=" ") from None


def number_list(option: str, text: str) -> list[float]:
    """``a,b,c`` or ``start:stop:step`` (stop included) as positive numbers (at most 1000):
    :func:`parse_list` plus the positivity check."""
    vals = parse_list(text, option, max_values=1000)
    for v in vals:
        if v <= 0:
            raise GearTwinError(f"every value must be > 0 (got {v:g})", key=option,
                                value=text, shown=repr(text))
    return vals


def nonnegative_number(option: str, value, hi: float | None = None,
                       unit: str = "") -> float:
    """``value`` (0 if None) as a finite number >= 0 (and <= hi), else GearTwinError
    naming ``option``."""
    u = f" {unit}" if unit else ""
    if value is None:
        return 0.0
    if not math.isfinite(value):
        raise GearTwinError("must be finite", key=option, value=value, shown=repr(value),
                            unit=unit or None)
    if value < 0 or (hi is not None and value > hi):
        rng = f"in [0, {hi:g}]" if hi is not None else ">= 0"
        raise GearTwinError(f"must be {rng}{u}", key=option, value=value, shown=f"{value:g}",
                            unit=unit or None)
    return float(value)


def positive_number(option: str, value, hi: float | None = None, unit: str = "") -> float:
    """``value`` as a finite number > 0 (and <= hi), else GearTwinError naming ``option``."""
    u = f" {unit}" if unit else ""
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise GearTwinError(f"must be a finite number{u}", key=option, value=value,
                            shown=repr(value), unit=unit or None)
    if value <= 0 or (hi is not None and value > hi):
        rng = f"in (0, {hi:g}]" if hi is not None else "> 0"
        raise GearTwinError(f"must be {rng}{u}", key=option, value=value, shown=f"{value:g}",
                            unit=unit or None)
    return float(value)


def integer_in(option: str, value, default: int, lo: int, hi: int) -> int:
    """``value`` (or ``default`` if None) as an int in [lo, hi], else GearTwinError."""
    if value is None:
        return int(default)
    if not lo <= value <= hi:
        raise GearTwinError(f"must be in [{lo}, {hi}]", key=option, value=value,
                            shown=f"{value}")
    return int(value)


# =========================================================================== modification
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


def add_grid_arguments(parser: argparse.ArgumentParser) -> None:
    """``--positions`` and ``--points``: the contact grid (default: the config's ``ltca``)."""
    parser.add_argument("--positions", type=int, default=None, metavar="N",
                        help="mesh positions per mesh cycle (default: "
                             "ltca.positions_per_mesh_cycle)")
    parser.add_argument("--points", type=int, default=None, metavar="N",
                        help="cells per contact line (default: ltca.points_per_contact_line)")


def resolve_modification(args: argparse.Namespace, pair: GearPair
                         ) -> tuple[Modification, str]:
    """(Modification, source label) of ``pair`` from the mutually exclusive option groups."""
    from gear_twin.core import check_scheme
    from gear_twin.core.flank import check_coefficients
    cfg, geo = pair.cfg, pair.geo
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
        check_scheme(cfg, geo, args.scheme)   # names schemes[i].a / .b of the config
        return Modification.from_scheme(cfg.scheme(args.scheme)), f"scheme {args.scheme}"
    if phys:
        r = nonnegative_number("--tip-relief-um", args.tip_relief_um, unit="um")
        c = nonnegative_number("--crown-um", args.crown_um, unit="um")
        try:
            return pair.from_physical(PhysicalModification(from_um(r), from_um(c))), "physical"
        except GearTwinError as exc:   # names the amount: say its option and value
            option = MODIFICATION_OPTIONS.get(exc.key)
            if option is None:
                raise
            value = c if option == "--crown-um" else r
            raise exc.renamed(option, value=value, shown=f"{value:g}", unit="um") from None
    a = nonnegative_number("--a", args.a, A_MAX, "(1/mm)")
    b = nonnegative_number("--b", args.b, None, f"(1/{unit})")
    try:
        check_coefficients(geo, cfg.modification, a, b)
    except GearTwinError as exc:
        raise exc.renamed(MODIFICATION_OPTIONS[exc.key]) from None
    return Modification(a, b), "coefficients"


# =========================================================================== optimizer
def add_stiffness_arg(parser: argparse.ArgumentParser) -> None:
    """``--stiffness ltca|synthetic``."""
    parser.add_argument("--stiffness", choices=("ltca", "synthetic"), default="ltca",
                        help="mesh stiffness source: ltca (TVMS from the three-load LTCA "
                             "fit, default) or synthetic (closed-form stand-in, trials only)")


def add_verification_args(parser: argparse.ArgumentParser) -> None:
    """``--tie-tolerance-um`` (``verification.tie_tolerance_um``)."""
    parser.add_argument("--tie-tolerance-um", type=float, default=None, metavar="UM",
                        help="designs whose amounts differ by no more than this are "
                             "equivalent (default: verification.tie_tolerance_um; null: "
                             "the ISO 1328 tolerances of tolerance.iso1328_grade)")


def verifier_from_args(args: argparse.Namespace, ctx: EvaluationContext) -> Verifier:
    """The verifier of ``ctx`` (the fine grid, the FE when cached) with
    ``--tie-tolerance-um``; built before the GA so that a bad value stops it first."""
    from gear_twin.core.optimize import Verifier
    s = ctx.cfg.verification
    t = getattr(args, "tie_tolerance_um", None)
    if t is not None:
        s = replace(s, tie_tolerance_um=positive_number("--tie-tolerance-um", t, 1000.0,
                                                        "um"))
    return Verifier.of(ctx, s)


def add_conditions_args(parser: argparse.ArgumentParser) -> None:
    """``--loads``, ``--speeds-rpm``, ``--weights``."""
    parser.add_argument("--loads", metavar="LIST", default=None,
                        help="pinion torques N m: start:stop:step or a,b,c "
                             "(default: operating.loads_Nm of the config, 100:400:50)")
    parser.add_argument("--speeds-rpm", metavar="LIST", default=None,
                        help="pinion speeds rpm (default: operating.speeds_rpm, 5000)")
    parser.add_argument("--weights", metavar="LIST", default=None,
                        help="duty-cycle weights, one per load x speed, load-major "
                             "(default: equal, the paper's Eq. 34 mean)")


def add_backend_args(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` or ``--scheduler ADDR`` (mutually exclusive)."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local process pool size (default: all cores); 1 = serial")
    g.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="Dask scheduler tcp://HOST:PORT (dask.distributed)")


def add_ga_args(parser: argparse.ArgumentParser) -> None:
    """``--pop``, ``--generations``, ``--seed``."""
    parser.add_argument("--pop", type=int, default=None, metavar="N",
                        help="GA population (default: optimizer.population)")
    parser.add_argument("--generations", type=int, default=None, metavar="N",
                        help="GA generations (default: optimizer.generations)")
    parser.add_argument("--seed", type=int, default=None, metavar="S",
                        help="GA seed (default: optimizer.seed)")


def add_mesh_harmonics_arg(parser: argparse.ArgumentParser) -> None:
    """``--mesh-harmonics N``: the band-limited objective (Eq. 35 over harmonics 1..N)."""
    parser.add_argument("--mesh-harmonics", type=int, default=None, metavar="N",
                        help="keep the mesh harmonics 1..N in the RMS acceleration X "
                             "(default: objective.mesh_harmonics, null = all)")


def config_with_band(args: argparse.Namespace, cfg):
    """``cfg`` with ``objective.mesh_harmonics`` = ``--mesh-harmonics`` (if given)."""
    from gear_twin.config import config_with
    n = getattr(args, "mesh_harmonics", None)
    if n is None:
        return cfg
    integer_in("--mesh-harmonics", n, n, 1, cfg.dynamics.harmonics)
    return config_with(cfg, {"objective": {"mesh_harmonics": int(n)}})


def conditions_from_args(args: argparse.Namespace, cfg) -> tuple[Condition, ...]:
    """Working conditions from ``--loads/--speeds-rpm/--weights`` over the config."""
    from gear_twin.config import MAX_CONDITIONS
    from gear_twin.core.optimize import make_conditions
    # an option given empty (--loads=) is an error, not "use the default"
    loads = parse_list(args.loads, "--loads") if args.loads is not None \
        else list(cfg.operating.loads)
    speeds = parse_list(args.speeds_rpm, "--speeds-rpm") if args.speeds_rpm is not None \
        else list(cfg.operating.speeds_rpm)
    weights = parse_list(args.weights, "--weights") if args.weights is not None else None
    if weights is None and args.loads is None and args.speeds_rpm is None:
        weights = list(cfg.operating.weights)
    if len(loads) * len(speeds) > MAX_CONDITIONS:
        raise GearTwinError(f"--loads x --speeds-rpm: {len(loads)} x {len(speeds)} = "
                            f"{len(loads) * len(speeds)} working conditions, at most "
                            f"{MAX_CONDITIONS} (the bound of operating.loads_Nm x speeds_rpm)")
    return make_conditions(loads, speeds, weights)


def context_from_args(args: argparse.Namespace, cfg,
                      conditions=None) -> EvaluationContext:
    """The evaluation context of the config's gear pair with the ``--stiffness`` provider."""
    from gear_twin.core import GearPair
    from gear_twin.core.optimize import EvaluationContext, SyntheticProvider
    provider = SyntheticProvider() if getattr(args, "stiffness", "ltca") == "synthetic" else None
    return EvaluationContext.from_config(cfg, conditions=conditions, provider=provider,
                                         pair=GearPair(cfg))


def evaluator_from_args(args: argparse.Namespace, ctx: EvaluationContext) -> Evaluator:
    """The evaluator of ``--workers`` / ``--scheduler`` (default: a pool of all cores).

    The pool never has more workers than candidates per generation (``--pop``): the
    others would only start and idle."""
    from gear_twin.core.optimize import Evaluator
    if args.scheduler:
        return Evaluator(ctx, backend="dask", scheduler=args.scheduler)
    n = workers_option("--workers", args.workers)
    if n is None:
        n = os.cpu_count() or 1
    pop = ga_settings(args, ctx.cfg)[0] if hasattr(args, "pop") else n
    n = min(n, pop)
    if n == 1:
        return Evaluator(ctx, backend="serial")
    return Evaluator(ctx, backend="pool", workers=n)


# =========================================================================== misalignment
def add_misalignment_args(parser: argparse.ArgumentParser, design: bool = False,
                          robust: bool = False) -> None:
    """``--f-ma-um``, ``--f-hb-um``, ``--shaft-deflection`` (the config's ``misalignment``
    section); with ``design`` ``--lead-slope-um`` (the lead slope correction C_β of the
    analysed modification); with ``robust`` the GA's ``--lead-slope-bounds-um`` and the
    robust objective ``--robust``, ``--robust-points``, ``--f-ma-range-um``,
    ``--iso1328-grade``, ``--tolerance-scale`` (the ``tolerance`` section)."""
    g = parser.add_argument_group("misalignment (um over the face, along the line of "
                                  "action; > 0 opens the gap at z = +b/2)")
    g.add_argument("--f-ma-um", type=float, default=None, metavar="F",
                   help="mesh misalignment f_ma (default: misalignment.f_ma_um)")
    g.add_argument("--f-hb-um", type=float, default=None, metavar="F",
                   help="helix slope deviation f_Hbeta (default: misalignment.f_hb_um)")
    g.add_argument("--shaft-deflection", action="store_true", default=None,
                   help="add the shafts' static tilt under load (12-DOF static solution)")
    if design:
        g.add_argument("--lead-slope-um", type=float, default=None, metavar="C",
                       help="lead slope correction C_beta of the modification (um over "
                            "the face; -f cancels a deviation f)")
    if robust:
        g.add_argument("--lead-slope-bounds-um", metavar="LO,HI", default=None,
                       help="GA bounds of the lead slope correction, the third design "
                            "variable (default: misalignment.lead_slope_bounds_um)")
        r = parser.add_argument_group("robust objective (Eq. 34 over f_ma x ISO 1328 "
                                      "tolerances)")
        r.add_argument("--robust", action="store_true",
                       help="minimise the mean of Eq. 34 over the tolerance distribution")
        r.add_argument("--robust-points", type=int, default=None, metavar="N",
                       help="quadrature nodes (default: tolerance.points)")
        r.add_argument("--f-ma-range-um", metavar="LO,HI", default=None,
                       help="uniform range of the mesh misalignment (default: "
                            "tolerance.f_ma_range_um)")
        r.add_argument("--iso1328-grade", type=int, default=None, metavar="A",
                       help="ISO 1328-1 grade of the amounts' tolerances (default: "
                            "tolerance.iso1328_grade)")
        r.add_argument("--tolerance-scale", type=float, default=None, metavar="S",
                       help="factor on the ISO 1328 tolerances (default: tolerance.scale)")


def config_with_misalignment_args(args: argparse.Namespace, cfg):
    """``cfg`` with the misalignment / tolerance options of :func:`add_misalignment_args`
    merged in (a bad value raises ConfigError naming the config key)."""
    from gear_twin.config import config_with
    mis: dict = {}
    tol: dict = {}
    for opt, key in (("f_ma_um", "f_ma_um"), ("f_hb_um", "f_hb_um")):
        if getattr(args, opt, None) is not None:
            mis[key] = getattr(args, opt)
    if getattr(args, "shaft_deflection", None):
        mis["shaft_deflection"] = True
    for opt, section, key in (("lead_slope_bounds_um", mis, "lead_slope_bounds_um"),
                              ("f_ma_range_um", tol, "f_ma_range_um")):
        text = getattr(args, opt, None)
        if text is not None:
            section[key] = parse_list(text, "--" + opt.replace("_", "-"), max_values=2)
    for opt, key in (("robust_points", "points"), ("iso1328_grade", "iso1328_grade"),
                     ("tolerance_scale", "scale")):
        if getattr(args, opt, None) is not None:
            tol[key] = getattr(args, opt)
    over = {k: v for k, v in (("misalignment", mis), ("tolerance", tol)) if v}
    return config_with(cfg, over) if over else cfg


def with_lead_slope(args: argparse.Namespace, mod: Modification) -> Modification:
    """``mod`` with ``--lead-slope-um`` (if given) as its lead slope correction."""
    value = getattr(args, "lead_slope_um", None)
    if value is None:
        return mod
    if not math.isfinite(value):
        raise GearTwinError("must be finite", key="--lead-slope-um", value=value,
                            shown=f"{value}", unit="um")
    try:
        return Modification(mod.a, mod.b, from_um(value))
    except GearTwinError as exc:
        if exc.key != "lead_slope":
            raise
        raise exc.renamed("--lead-slope-um", value=value, shown=f"{value:g}",
                          unit="um") from None
