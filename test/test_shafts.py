"""The shaft-bearing system model (dynamics.model: shafts) against independent references.

References: closed forms (simply supported Timoshenko beam, two-disk torsion), the
unreduced FE eigen / static solution (the Craig–Bampton reduction's check), the lumped
12-DOF model (the rigid, massless limit), the config's published supports (the default's
fit), and ROSS (``ross-rotordynamics``, skipped when it is not installed: it is a 1.3 GB
reference, not a dependency — requirements-reference.txt).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import eigh

from gear_twin.config.loader import config_with, load_config
from gear_twin.config.shafts_section import Bearing, ShaftConfig, ShaftSegment
from gear_twin.core.contact.misalignment import shaft_slope_per_Nm
from gear_twin.core.dynamics.model import DynamicModel
from gear_twin.core.dynamics.modes import modes
from gear_twin.core.dynamics.shafts import ShaftModel
from gear_twin.core.dynamics.shafts_elements import beam_element, shear_coefficient
from gear_twin.core.dynamics.stiffness import synthetic_stiffness
from gear_twin.errors import ConfigError

E, NU, RHO = 2.1e11, 0.3, 7850.0
K_MESH = 4.5e8


def shafts_cfg(cfg=None, **shafts):
    cfg = cfg or load_config()
    return dataclasses.replace(cfg, dynamics=dataclasses.replace(cfg.dynamics, model="shafts"),
                               shafts=dataclasses.replace(cfg.shafts, **shafts))


def one_segment_shaft(L, d, bearings, gear_at, coupling_at=None, rho=RHO):
    return ShaftConfig((ShaftSegment(L, d, 0.0, E, NU, rho),), gear_at, tuple(bearings),
                       coupling_at)


def timoshenko_ss(n, L, d):
    """Lower root of the simply supported Timoshenko beam's frequency equation (Hz):
    (ρAω² − κGAk²)(ρIω² − EIk² − κGA) = (κGAk)², k = nπ/L."""
    A, I = math.pi * d ** 2 / 4, math.pi * d ** 4 / 64
    kGA = shear_coefficient(d, 0.0, NU) * E / (2 * (1 + NU)) * A
    k = n * math.pi / L
    a = RHO * A * RHO * I
    b = -(RHO * A * (E * I * k ** 2 + kGA) + RHO * I * kGA * k ** 2)
    c = kGA * k ** 2 * E * I * k ** 2
    w2 = (-b - math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return math.sqrt(w2) / (2 * math.pi)


def test_simply_supported_timoshenko_beam_matches_the_closed_form():
    """A stubby shaft (L/d = 5) on near-rigid pins: the first three bending frequencies
    within 0.1 % of the Timoshenko closed form (40 elements: discretisation error < 1e-4;
    the pins at 1e15 N/m are 6e6 times the beam's stiffness), twice each (x–z and y–z
    planes). Euler–Bernoulli would be > 4 % high for mode 1, so shear is really in."""
    L, d = 0.2, 0.04
    pin = Bearing(0.0, 1e15, 1e15, 0.0, 0.0, 0.0)
    shaft = one_segment_shaft(L, d, [pin, dataclasses.replace(pin, at=L, axial=0.0)], L / 2)
    f = ShaftModel("beam", shaft, L / 40, (0.0, 0.0, 0.0), None).frequencies_Hz()
    A, I = math.pi * d ** 2 / 4, math.pi * d ** 4 / 64
    for n in (1, 2, 3):
        ref = timoshenko_ss(n, L, d)
        assert np.sum(np.abs(f / ref - 1) < 1e-3) == 2, (n, ref)
    euler = (math.pi / L) ** 2 * math.sqrt(E * I / (RHO * A)) / (2 * math.pi)
    assert euler / timoshenko_ss(1, L, d) > 1.04


def test_two_disk_torsion_matches_the_closed_form():
    """Massless shaft (ρ = 1e-3 kg/m³) between a coupling-side rotor J1 (through the
    coupling k_c) and the gear disk J2: f = sqrt(k (1/J1 + 1/J2)) / 2π with k the series
    GJ/L + coupling. Within 1e-6 (the shaft's inertia is 1e-12 of the disks')."""
    L, d, kc, J1, J2 = 0.2, 0.03, 5e4, 0.05, 0.01
    brg = [Bearing(0.0, 1e9, 1e9, 0.0, 0.0, 0.0), Bearing(L, 1e9, 0.0, 0.0, 0.0, 0.0)]
    shaft = one_segment_shaft(L, d, brg, L, coupling_at=0.0, rho=1e-3)
    f = ShaftModel("t", shaft, 0.02, (0.0, 0.0, J2), (kc, J1)).frequencies_Hz()
    GJ = E / (2 * (1 + NU)) * math.pi * d ** 4 / 32
    k = 1.0 / (L / GJ + 1.0 / kc)
    ref = math.sqrt(k * (1 / J1 + 1 / J2)) / (2 * math.pi)
    assert f[0] < 1e-6 * ref                      # the free rotation
    assert f[1] == pytest.approx(ref, rel=1e-6)


def test_default_shafts_reproduce_the_published_supports():
    """The embedded shafts + bearings, condensed onto each gear node, give the config's
    supports (radial, axial: the fitted values, rounded to 5 digits in the YAML, so 1e-4;
    tilt: k_radial L²/4 of the supports' own rule, 1e-4) and no radial–tilt coupling
    (gear midway: below 1e-9 of the diagonal terms)."""
    cfg = load_config()
    m = DynamicModel(shafts_cfg(cfg))
    sup = cfg.supports
    for i, s in enumerate(m.system.shafts):
        k = s.gear_node_stiffness()
        for dof, ref in ((0, sup.radial[i]), (1, sup.radial[i]), (2, sup.axial[i]),
                         (3, sup.tilt[i]), (4, sup.tilt[i])):
            assert k[dof, dof] == pytest.approx(ref, rel=1e-4), (s.name, dof)
        assert abs(k[0, 4]) < 1e-9 * math.sqrt(k[0, 0] * k[4, 4])


def test_reduced_system_matches_the_unreduced_eigen_solution():
    """Craig–Bampton with the retained modes of the convergence check: every coupled mode
    (mesh stiffness K_MESH) below shafts.frequency_limit_Hz within 2x the check's tolerance
    of the unreduced FE eigen solution (the check is on each free shaft; the coupled
    system converges alike, the reduction is exact at the gear nodes)."""
    cfg = shafts_cfg()
    m = DynamicModel(cfg)
    K, M, g = m.system.full_matrices()
    w2 = eigh(K + K_MESH * np.outer(g, g), M, eigvals_only=True)
    full = np.sqrt(np.clip(w2[1:], 0, None)) / (2 * math.pi)   # drop the free rotation ψ
    red = m.natural_frequencies(K_MESH)
    lim = cfg.shafts.frequency_limit_Hz
    ref = full[full < lim]
    assert ref.size > 10
    np.testing.assert_allclose(red[:ref.size], ref, rtol=2 * cfg.shafts.convergence_tolerance)
    # and with too few retained modes the check fails (so it can see something)
    few = DynamicModel(shafts_cfg(retained_modes=2)).natural_frequencies(K_MESH)
    n = min(few.size, ref.size)
    assert np.max(np.abs(few[:n] / ref[:n] - 1)) > 10 * cfg.shafts.convergence_tolerance


def test_reduced_response_matches_all_modes_kept():
    """X (Eq. 35) at three speeds with the converged reduction vs all interior modes kept
    (= the unreduced system): within 1 %. The receptance along g sums over the modes."""
    k = synthetic_stiffness(48, mean=K_MESH, ripple=0.08)
    auto, every = DynamicModel(shafts_cfg()), DynamicModel(shafts_cfg(retained_modes=200))
    assert every.system.size > auto.system.size
    for speed in (2000.0, 5000.0, 8000.0):
        assert auto.rms_accel(k, 250.0, speed) == pytest.approx(
            every.rms_accel(k, 250.0, speed), rel=1e-2)


def rigid_massless(cfg, stiff=1e5, light=1e-6, couplings=False):
    """Shafts of the lumped supports: two bearings k_r/2, k_a/2 at ±L/2 with
    L = 2 sqrt(k_tilt / k_radial), shafts ``stiff`` x stiffer and ``light`` x lighter, no
    couplings (``couplings``: the drive line's at the shaft ends, the rotor mode retained
    — the convergence check cannot see it next to the stiffened shafts' modes)."""
    shafts = {}
    for i, name in enumerate(("pinion", "gear")):
        kr, ka, kt = cfg.supports.radial[i], cfg.supports.axial[i], cfg.supports.tilt[i]
        half = math.sqrt(kt / kr)
        L = 4 * half
        seg = ShaftSegment(L, 0.04, 0.0, E * stiff, NU, RHO * light)
        brg = tuple(Bearing(L / 2 + s * half, kr / 2, ka / 2, 0.0, 0.0, 0.0) for s in (-1, 1))
        shafts[name] = ShaftConfig((seg,), L / 2, brg, (0.0, L)[i] if couplings else None)
    if couplings:
        shafts["retained_modes"] = 2
    return shafts_cfg(cfg, element_length=0.01, **shafts)


def test_rigid_massless_shafts_reduce_to_the_lumped_model():
    """The lumped 12-DOF model is the limit: its 11 natural frequencies (with the mesh)
    within 1e-4 (the shafts' compliance is 1e-5 of the bearings', their mass 1e-6 of the
    blanks': measured 3e-5), its structure receptance at 40 frequencies within 3e-3 (next
    to a resonance with ζ = 0.02 a relative frequency shift is amplified up to 1/ζ = 50x)
    and X at three speeds within 1e-3."""
    cfg = load_config()
    lumped, shafts = DynamicModel(cfg), DynamicModel(rigid_massless(cfg))
    np.testing.assert_allclose(shafts.natural_frequencies(K_MESH)[:11],
                               lumped.natural_frequencies(K_MESH), rtol=1e-4)
    w = np.linspace(2e3, 2e5, 40)
    np.testing.assert_allclose(shafts.structure_receptance(w), lumped.structure_receptance(w),
                               rtol=3e-3)
    k = synthetic_stiffness(48, mean=K_MESH, ripple=0.08)
    for speed in (1000.0, 4000.0, 7000.0):
        assert shafts.rms_accel(k, 250.0, speed) == pytest.approx(
            lumped.rms_accel(k, 250.0, speed), rel=1e-3)
    # the default (flexible, massive) shafts do differ: the comparison can fail
    flex = DynamicModel(shafts_cfg(cfg))
    assert abs(flex.rms_accel(k, 250.0, 7000.0) / lumped.rms_accel(k, 250.0, 7000.0) - 1) > 0.05


def test_modes_of_the_shafts_model_split_the_energy_exactly():
    """modes() on the shafts model: pinion shaft + gear shaft + mesh strain energy = 1 per
    mode (1e-9), each part >= 0 (positive semi-definite blocks), frequencies equal to the
    modal route's (1e-6)."""
    m = DynamicModel(shafts_cfg())
    md = modes(m, K_MESH)
    assert md.energy_shares.shape[1] == 3
    np.testing.assert_allclose(md.energy_shares.sum(axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(md.frequencies_Hz, m.natural_frequencies(K_MESH), rtol=1e-6)
    assert md.energy_shares.min() > -1e-12


def test_shaft_slope_matches_the_unreduced_static_solution():
    """ISO 6336-1 f_sh: the gap slope per N·m (misalignment Eq. 3) from the modal statics
    equals the unreduced FE static solution's (1e-6: the constraint modes are the exact
    statics); with the gear off-centre (70 mm of 200) the shaft tilts under load, and the
    slope differs from the lumped supports' by more than 5 %."""
    cfg = load_config()
    base = cfg.shafts
    pin = dataclasses.replace(base.pinion, gear_at=0.07)
    m = DynamicModel(shafts_cfg(cfg, pinion=pin))
    s = shaft_slope_per_Nm(m, K_MESH)
    K, M, g = m.system.full_matrices()
    n1 = m.system.shafts[0].K.shape[0]
    f = np.zeros(K.shape[0])
    f[m.system.shafts[0].torque_dof] = 1.0
    f[n1 + m.system.shafts[1].torque_dof] = -m.Rb[1] / m.Rb[0]
    x = np.linalg.lstsq(K + K_MESH * np.outer(g, g), f, rcond=None)[0]
    b1, b2 = m.system.shafts[0].boundary, n1 + m.system.shafts[1].boundary
    phi, b = m.geo.working_pressure_angle, m.geo.common_face_width
    dtx, dty = x[b1[3]] - x[b2[3]], x[b1[4]] - x[b2[4]]
    ref = -b * (dty * math.sin(phi) - dtx * math.cos(phi))
    assert s == pytest.approx(ref, rel=1e-6)
    assert abs(s / shaft_slope_per_Nm(DynamicModel(cfg), K_MESH) - 1) > 0.05


@pytest.mark.parametrize("override, key", [
    ({"pinion": {"gear_at_mm": 250.0}}, "shafts.pinion.gear_at_mm = 250.0: outside"),
    ({"gear": {"bearings": [{"at_mm": -5.0, "radial_N_per_m": 1e9, "axial_N_per_m": 1e9,
                             "tilt_Nm_per_rad": 1e6, "radial_damping_Ns_per_m": 0.0,
                             "axial_damping_Ns_per_m": 0.0}]}},
     "shafts.gear.bearings[0].at_mm = -5.0: outside"),
    ({"pinion": {"segments": [{"length_mm": 0.0, "outer_diameter_mm": 30.0,
                               "inner_diameter_mm": 0.0}]}},
     "shafts.pinion.segments[0].length_mm = 0.0: must be in (0"),
    ({"gear": {"bearings": [{"at_mm": 50.0, "radial_N_per_m": 1e9, "axial_N_per_m": 1e9,
                             "tilt_Nm_per_rad": 0.0, "radial_damping_Ns_per_m": 0.0,
                             "axial_damping_Ns_per_m": 0.0}]}},
     "shafts.gear.bearings = '1 bearings': the shaft is not supported"),
    ({"pinion": {"segments": [{"length_mm": 200.0, "outer_diameter_mm": 30.0,
                               "inner_diameter_mm": 30.0}]}},
     "shafts.pinion.segments[0].inner_diameter_mm = 30.0: must be smaller"),
])
def test_bad_shafts_input_is_one_line_naming_the_key(override, key):
    """Each bad input is refused at load with one line that starts with its key."""
    with pytest.raises(ConfigError) as e:
        config_with(load_config(), {"shafts": override})
    assert str(e.value).startswith(key) and "\n" not in str(e.value)


# ------------------------------------------------------------------ ROSS (reference only)
def test_elements_equal_ross_shaft_element_matrices():
    """Our Timoshenko element = ROSS ShaftElement (shear, rotary inertia, Cowper κ, no
    gyroscopics) to 1e-12 of the largest entry, solid and hollow."""
    rs = pytest.importorskip("ross", reason="ross-rotordynamics is not installed "
                             "(pip install -r requirements-reference.txt)")
    steel = rs.Material(name="st", rho=RHO, E=E, Poisson=NU)
    for L, do, di in ((0.1, 0.04, 0.0), (0.02, 0.05, 0.02)):
        el = rs.ShaftElement(L=L, idl=di, odl=do, material=steel, gyroscopic=False)
        K, M = beam_element(L, do, di, E, NU, RHO)
        assert np.abs(el.K() - K).max() < 1e-12 * np.abs(K).max()
        assert np.abs(el.M() - M).max() < 1e-12 * np.abs(M).max()


def test_pinion_rotor_matches_ross_modal_analysis():
    """The default pinion shaft with its blank and bearings (no coupling): its first 20
    elastic frequencies within 1 % of ROSS's run_modal at speed 0 (same mesh of nodes)."""
    rs = pytest.importorskip("ross", reason="ross-rotordynamics is not installed "
                             "(pip install -r requirements-reference.txt)")
    from gear_twin.core.dynamics.shafts_elements import node_positions
    cfg = load_config()
    sh = dataclasses.replace(cfg.shafts.pinion, coupling_at=None)
    disk = (0.576, 1.54e-4, 2.04e-4)
    ours = ShaftModel("pinion", sh, cfg.shafts.element_length, disk, None).frequencies_Hz()
    nodes = node_positions(sh, cfg.shafts.element_length)
    mat = rs.Material(name="st", rho=cfg.material.density, E=cfg.material.youngs_modulus,
                      Poisson=cfg.material.poisson_ratio)
    bounds = np.cumsum([0.0] + [s.length for s in sh.segments])
    els = []
    for a, b in zip(nodes[:-1], nodes[1:]):
        s = sh.segments[int(np.searchsorted(bounds, 0.5 * (a + b))) - 1]
        els.append(rs.ShaftElement(L=b - a, idl=s.inner_diameter, odl=s.outer_diameter,
                                   material=mat, gyroscopic=False))
    gn = int(np.argmin(abs(nodes - sh.gear_at)))
    rotor = rs.Rotor(els, [rs.DiskElement(n=gn, m=disk[0], Id=disk[1], Ip=disk[2])],
                     [rs.BearingElement(n=int(np.argmin(abs(nodes - b.at))), kxx=b.radial,
                                        cxx=0.0, kzz=b.axial) for b in sh.bearings])
    wn = np.sort(rotor.run_modal(speed=0.0, num_modes=40, sparse=False).wn) / (2 * math.pi)
    np.testing.assert_allclose(ours[1:21], wn[:20], rtol=1e-2)


def test_uncertainty_varies_bearings_shafts_and_masses():
    """gear-twin uncertainty's system factors on the shafts model: at the nominal value
    (1) the objective is unchanged (1e-12); bearings x2 and shafts x2 together scale the
    static stiffness at the gear nodes by exactly 2 (K is linear in both: 1e-9); masses
    x1.25 lower every natural frequency of the pinion shaft without its coupling by
    sqrt(1.25) (M scales as a whole; the motor rotor is not scaled: 1e-9); the
    study reports 6 variants and a claim count k <= 6."""
    from gear_twin.core.dynamics.shafts_variants import scaled_config
    from gear_twin.core.flank.modification import PhysicalModification as P
    from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider, evaluate
    from gear_twin.core.optimize.uncertainty import Variant, study, variant_context
    cfg = shafts_cfg()
    ctx = EvaluationContext.from_config(cfg, provider=SyntheticProvider())
    design = {"ours_400": P(40e-6, 20e-6), "ours_full": P(20e-6, 10e-6)}
    base = evaluate(design["ours_full"], ctx).objective
    for p in ("bearing_stiffness_factor", "shaft_stiffness_factor", "mass_factor"):
        c = variant_context(ctx, Variant(p, 1.0, 1.0))
        assert evaluate(design["ours_full"], c).objective == pytest.approx(base, rel=1e-12), p
    m = ctx.model
    both = scaled_config(scaled_config(cfg, m.m, m.Ip, m.Id, "bearing_stiffness_factor", 2.0),
                         m.m, m.Ip, m.Id, "shaft_stiffness_factor", 2.0)
    stiff = DynamicModel(both)
    for s0, s2 in zip(m.system.shafts, stiff.system.shafts):
        np.testing.assert_allclose(s2.gear_node_stiffness(), 2 * s0.gear_node_stiffness(),
                                   rtol=1e-9, atol=1e-9 * np.abs(s0.gear_node_stiffness()).max())
    free = shafts_cfg(pinion=dataclasses.replace(cfg.shafts.pinion, coupling_at=None))
    f0 = DynamicModel(free).system.shafts[0].frequencies_Hz()[1:]
    heavy = DynamicModel(scaled_config(free, m.m, m.Ip, m.Id, "mass_factor", 1.25))
    np.testing.assert_allclose(heavy.system.shafts[0].frequencies_Hz()[1:] * math.sqrt(1.25),
                               f0, rtol=1e-9)
    res = study(ctx, design, parameters=("bearing_stiffness_factor", "shaft_stiffness_factor",
                                         "mass_factor"), progress=False)
    assert res.n_variants == 6


def test_printed_torsion_variant_on_the_shafts_model():
    """The uncertainty's printed-torsion model (g's torsion terms × cos φ) on the shafts:
    modes() (full reduced matrices) and the modal route give the same frequencies (1e-6),
    so the factor is applied once on both routes."""
    from gear_twin.core.optimize.uncertainty import PrintedTorsionModel
    m = PrintedTorsionModel(shafts_cfg())
    np.testing.assert_allclose(modes(m, K_MESH).frequencies_Hz, m.natural_frequencies(K_MESH),
                               rtol=1e-6)
    assert m.projection_vector()[5] == pytest.approx(
        DynamicModel(shafts_cfg()).projection_vector()[5] * math.cos(m.phi), rel=1e-12)


def test_ltca_cli_gives_iso_the_shaft_tilt_as_f_sh(tmp_path, capsys):
    """``ltca --json`` with the shafts model, the pinion off-centre and shaft deflection on:
    ISO method C gets f_sh = s_sh T (the shafts' static tilt, µm, 1e-9) and f_ma = 0, so
    F_βx = 1.33 f_sh (ISO 6336-1, B1 = 1; 1e-9); the LTCA's K_Hβ exceeds 1."""
    import json
    from gear_twin.cli.main import main
    cfgfile = tmp_path / "c.yaml"
    cfgfile.write_text("dynamics: {model: shafts}\nmisalignment: {shaft_deflection: true}\n"
                       "shafts: {pinion: {gear_at_mm: 70.0}}\n")
    assert main(["ltca", "--torque", "400", "--json", "--config", str(cfgfile)]) == 0
    d = json.loads(capsys.readouterr().out)
    iso = d["khb_iso"]
    f_sh = d["misalignment"]["shaft_um_per_Nm"] * 400.0
    assert f_sh > 1.0
    assert iso["f_sh_um"] == pytest.approx(f_sh, rel=1e-9)
    assert abs(iso["f_ma_um"]) < 1e-9 * f_sh
    assert iso["F_betax_um"] == pytest.approx(1.33 * f_sh, rel=1e-9)
    assert d["face_load"]["khb"] > 1.1
