"""Options shared by ``gear-twin dynamics``, ``optimize`` and ``schemes`` (not a command).

Lists: ``--loads 100:400:50`` (start:stop:step, stop included) or ``100,150,400``;
``--speeds-rpm 5000`` or ``3000,5000``; ``--weights 1,2,1,…`` (one per load x speed).
Back ends: ``--workers N`` (process pool, default all cores; 1 = serial in-process) or
``--scheduler tcp://HOST:PORT`` (Dask). Stiffness: ``--stiffness ltca`` (default, the
LTCA-based TVMS) or ``synthetic`` (closed-form stand-in, for quick trials only).
"""
from __future__ import annotations

import argparse
import math
import os

from gear_twin.core.flank.modification import Modification, PhysicalModification
from gear_twin.core.optimize.evaluator import Evaluator
from gear_twin.core.optimize.objective import (
    EvaluationContext,
    SyntheticProvider,
    make_conditions,
)
from gear_twin.errors import GearTwinError
from gear_twin.units import from_um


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
                raise GearTwinError(f"{option} {text!r}: start, stop and step must be finite")
            a, b, st = parts
            if st <= 0 or b < a:
                raise GearTwinError(f"{option} {text!r}: needs start:stop:step with "
                                    f"step > 0 and stop >= start")
            n = int(math.floor((b - a) / st + 1e-9)) + 1
            if n > max_values:
                raise GearTwinError(f"{option} {text!r}: more than {max_values} values")
            return [a + i * st for i in range(n)]
        vals = [float(p) for p in s.split(",") if p.strip()]
        if not vals:
            raise ValueError
        bad = [v for v in vals if not math.isfinite(v)]
        if bad:
            raise GearTwinError(f"{option} {text!r}: {bad[0]:g} is not a finite number")
        return vals
    except ValueError:
        raise GearTwinError(f"{option} {text!r}: expected numbers like 100:400:50 or "
                            f"100,250,400") from None


def add_stiffness_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--stiffness", choices=("ltca", "synthetic"), default="ltca",
                        help="mesh stiffness source: ltca (TVMS from the three-load LTCA "
                             "fit, default) or synthetic (closed-form stand-in, trials only)")


def add_conditions_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--loads", metavar="LIST", default=None,
                        help="pinion torques N m: start:stop:step or a,b,c "
                             "(default: operating.loads_Nm of the config, 100:400:50)")
    parser.add_argument("--speeds-rpm", metavar="LIST", default=None,
                        help="pinion speeds rpm (default: operating.speeds_rpm, 5000)")
    parser.add_argument("--weights", metavar="LIST", default=None,
                        help="duty-cycle weights, one per load x speed, load-major "
                             "(default: equal, the paper's Eq. 34 mean)")


def add_backend_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local process pool size (default: all cores); 1 = serial")
    g.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="Dask scheduler tcp://HOST:PORT (dask.distributed)")


def add_ga_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--pop", type=int, default=None, metavar="N",
                        help="GA population (default: optimizer.population)")
    parser.add_argument("--generations", type=int, default=None, metavar="N",
                        help="GA generations (default: optimizer.generations)")
    parser.add_argument("--seed", type=int, default=None, metavar="S",
                        help="GA seed (default: optimizer.seed)")


def conditions_from_args(args, cfg):
    """Working conditions from ``--loads/--speeds-rpm/--weights`` over the config."""
    # an option given empty (--loads=) is an error, not "use the default"
    loads = parse_list(args.loads, "--loads") if args.loads is not None \
        else list(cfg.operating.loads)
    speeds = parse_list(args.speeds_rpm, "--speeds-rpm") if args.speeds_rpm is not None \
        else list(cfg.operating.speeds_rpm)
    weights = parse_list(args.weights, "--weights") if args.weights is not None else None
    if weights is None and args.loads is None and args.speeds_rpm is None:
        weights = list(cfg.operating.weights)
    return make_conditions(loads, speeds, weights, ("--loads", "--speeds-rpm", "--weights"))


def context_from_args(args, cfg, conditions=None):
    provider = SyntheticProvider() if getattr(args, "stiffness", "ltca") == "synthetic" else None
    return EvaluationContext.from_config(cfg, conditions=conditions, provider=provider)


def evaluator_from_args(args, ctx):
    if args.scheduler:
        return Evaluator(ctx, backend="dask", scheduler=args.scheduler)
    n = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise GearTwinError(f"--workers {n}: must be >= 1")
    if n == 1:
        return Evaluator(ctx, backend="serial")
    return Evaluator(ctx, backend="pool", workers=n)


def add_modification_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("modification (default: unmodified)")
    g.add_argument("--a", type=float, default=None, help="profile coefficient a (1/mm, Eq. 24)")
    g.add_argument("--b", type=float, default=None,
                   help="axial coefficient b (1/unit, Eq. 27; unit = "
                        "modification.axial_length_unit)")
    g.add_argument("--tip-relief-um", type=float, default=None,
                   help="pinion tip relief (um, physical)")
    g.add_argument("--crown-um", type=float, default=None, help="pinion crown (um, physical)")
    g.add_argument("--scheme", default=None,
                   help="a named scheme of the config (scheme1..4: the paper's Table 3) "
                        "or 'unmodified'")


def candidate_from_args(args, cfg):
    """(candidate, description dict) from the modification options (exclusive groups)."""

    coef = args.a is not None or args.b is not None
    phys = args.tip_relief_um is not None or args.crown_um is not None
    named = args.scheme is not None
    if coef + phys + named > 1:
        raise GearTwinError("modification: give only one of --a/--b, "
                            "--tip-relief-um/--crown-um or --scheme")
    if named:
        s = cfg.scheme(args.scheme)
        return Modification(s.a, s.b), {"scheme": s.name, "a": s.a, "b": s.b}
    if phys:
        t = 0.0 if args.tip_relief_um is None else float(args.tip_relief_um)
        c = 0.0 if args.crown_um is None else float(args.crown_um)
        for opt, v in (("--tip-relief-um", t), ("--crown-um", c)):
            if not math.isfinite(v) or v < 0:
                raise GearTwinError(f"{opt} {v:g}: must be >= 0")
        return PhysicalModification(from_um(t), from_um(c)), {"tip_relief_um": t, "crown_um": c}
    a = 0.0 if args.a is None else float(args.a)
    b = 0.0 if args.b is None else float(args.b)
    try:
        mod = Modification(a, b)
    except GearTwinError as exc:   # "a = 0.5: must be ..." -> "--a = 0.5: must be ..."
        raise GearTwinError(f"--{exc}") from None
    return mod, {"a": a, "b": b}
