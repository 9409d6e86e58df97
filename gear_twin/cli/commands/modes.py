"""``gear-twin modes``: natural frequencies, mode shapes and mesh strain-energy shares.

The undamped 12-DOF model (:mod:`gear_twin.core.dynamics.modes`) with the mesh stiffness
frozen at the mean of the TVMS of the chosen modification at ``--torque`` (or at
``--k-mesh`` N/m): the 11 elastic modes, each with its frequency, the share of its modal
strain energy in the mesh (the rest is in the bearings), a modal damping estimate and the
DOF that carries most of its kinetic energy. ``--json`` adds the mode shapes.
``--plot FILE`` writes the bar chart (PNG).
"""
from __future__ import annotations

import argparse

from gear_twin.cli import checks, options
from gear_twin.cli.checks import plot_path
from gear_twin.cli.main import emit

HELP = "natural frequencies, mode shapes and mesh strain-energy shares of the 12-DOF model"
#: quantities the core names -> this command's options
QUANTITY_OPTIONS = {"torque_Nm": "--torque", "k_mesh": "--k-mesh"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--torque", type=float, default=250.0, metavar="NM",
                        help="pinion torque whose mean TVMS is the mesh stiffness "
                             "(default 250)")
    parser.add_argument("--k-mesh", type=float, default=None, metavar="N_PER_M",
                        help="use this mesh stiffness (N/m) instead of the TVMS mean")
    options.add_modification_arguments(parser)
    options.add_stiffness_arg(parser)
    parser.add_argument("--plot", metavar="FILE", default=None,
                        help="write the frequency / mesh-share chart (PNG)")


def _table(d: dict) -> str:
    lines = [f"mean mesh stiffness {d['mesh_stiffness_N_per_m']:.4e} N/m"
             + (f" (TVMS at {d['torque_Nm']:g} N m, {d['source']})" if d["torque_Nm"]
                else " (given)"),
             f"{'mode':>4} {'f (Hz)':>10} {'mesh share':>11} {'zeta':>7}  dominant DOF"]
    for r in d["modes"]:
        lines.append(f"{r['mode']:>4} {r['frequency_Hz']:>10.1f} "
                     f"{r['mesh_energy_share']:>11.4f} {r['damping_ratio']:>7.4f}  "
                     f"{r['dominant_dof']}")
    if d.get("plot"):
        lines.append(f"plot: {d['plot']}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import checked
    from gear_twin.core.dynamics import DynamicModel, modes, modes_at_load
    from gear_twin.core.optimize import Condition
    from gear_twin.report import modes_figure, save_figure
    plot = plot_path("--plot", args.plot)       # checked before any work
    cfg = checked(load_config(args.config))
    if args.k_mesh is not None:
        lo, hi = checks.K_MESH_RANGE
        m = modes.modes(DynamicModel(cfg), checks.bounded("--k-mesh", args.k_mesh, lo, hi, "N/m"))
        label = "given"
    else:
        torque = options.positive_number("--torque", args.torque, unit="N m")
        ctx = options.context_from_args(args, cfg, (Condition(torque, 1.0, 1.0),))
        mod, label = options.resolve_modification(args, ctx.pair)
        m = modes_at_load(ctx, mod, torque)
    out = m.to_dict()
    out.update({"config": cfg.source, "source": label,
                "stiffness": "given" if args.k_mesh is not None else args.stiffness})
    if plot:
        out["plot"] = str(save_figure(modes_figure(m), plot))
    emit(args, out, _table(out))
    return 0
