"""``gear-twin geometry``: derived geometry and ISO 6336-1 stiffness of the pair."""
from __future__ import annotations

import argparse

from gear_twin.cli.main import emit

HELP = "derived geometry and ISO 6336-1 (method B) stiffness of the gear pair"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    del parser  # only the common --config / --json


def _table(s: dict) -> str:
    def pair(v, fmt="{:.4f}"):
        return f"{fmt.format(v[0]):>12} {fmt.format(v[1]):>12}"
    iso = s["iso6336"]
    rows = [
        ("", f"{'pinion':>12} {'gear':>12}"),
        ("pitch diameter d (mm)", pair(s["pitch_diameter_mm"])),
        ("base diameter d_b (mm)", pair(s["base_diameter_mm"])),
        ("tip diameter d_a (mm)", pair(s["tip_diameter_mm"])),
        ("root diameter d_f (mm)", pair(s["root_diameter_mm"])),
        ("root form diameter d_Ff (mm)", pair(s["form_diameter_mm"])),
        ("tip thickness s_at (mm)", pair(s["tip_thickness_mm"])),
        ("blank mass (kg)", pair(s["mass_kg"])),
        ("center distance a (mm)", f"{s['center_distance_mm']:.4f}"),
        ("transverse pressure angle (deg)", f"{s['transverse_pressure_angle_deg']:.4f}"),
        ("working pressure angle (deg)", f"{s['working_pressure_angle_deg']:.4f}"),
        ("base helix angle (deg)", f"{s['base_helix_angle_deg']:.4f}"),
        ("transverse contact ratio eps_a", f"{s['transverse_contact_ratio']:.4f}"),
        ("overlap ratio eps_b", f"{s['overlap_ratio']:.4f}"),
        ("gear ratio i12", f"{s['gear_ratio']:.4f}"),
        ("ISO 6336-1 c'_th (N/(mm um))", f"{iso['single_stiffness_theoretical']:.3f}"),
        ("ISO 6336-1 c' (N/(mm um))", f"{iso['single_stiffness']:.3f}"
                                      f"  (C_M {iso['C_M']}, C_R {iso['C_R']}, "
                                      f"C_B {iso['C_B']:.4f})"),
        ("ISO 6336-1 c_gamma_alpha", f"{iso['mesh_stiffness_alpha']:.3f}"),
        ("ISO 6336-1 c_gamma_beta", f"{iso['mesh_stiffness_beta']:.3f}"),
    ]
    return "\n".join(f"{k:<34} {v}" for k, v in rows)


def run(args: argparse.Namespace) -> int:
    from gear_twin.config import load_config
    from gear_twin.core import GearGeometry, checked
    cfg = checked(load_config(args.config))
    summary = GearGeometry.from_config(cfg).summary()
    summary["config"] = cfg.source
    emit(args, summary, _table(summary))
    return 0
