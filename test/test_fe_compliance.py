"""FE tooth compliance (issue 13): elasticity, influence, cache, switch, CLI, bad input.

The default run uses a coarse mesh (``COARSE``: 0.8 m_n on the flank, 3 m_n elsewhere and
along the face, 11-12 k degrees of freedom per gear; ``COARSEST`` for the plumbing tests);
the fine mesh of the embedded config is the slow-marked test at the end.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gear_twin.cli.main import main
from gear_twin.config.loader import config_with, load_config
from gear_twin.core.contact.fe import build as fe_build
from gear_twin.core.contact.fe import cache
from gear_twin.core.contact.fe.elasticity import elastic_model
from gear_twin.core.contact.fe.mesh import MeshSizes, SegmentMesh, _extrude, segment_mesh
from gear_twin.core.geometry import GearGeometry
from gear_twin.core.pair import GearPair
from gear_twin.errors import ConfigError, GearTwinError

COARSE = {"flank_size": 0.8, "body_size": 3.0, "layer_size": 3.0}
#: coarser still, for the cache and CLI tests (they check plumbing, not numbers)
COARSEST = {"flank_size": 1.2, "body_size": 4.0, "layer_size": 4.0, "segment_teeth": 3}


def _fe_cfg(cfg=None, **changes):
    cfg = cfg or load_config()
    return dataclasses.replace(cfg, fe=dataclasses.replace(cfg.fe, compliance="fe",
                                                           **{**COARSE, **changes}))


@pytest.fixture(scope="module")
def coarse(tmp_path_factory):
    """The default pair's coarse FE compliance, built once into a module tmp cache."""
    folder = tmp_path_factory.mktemp("fe_cache")
    cfg = _fe_cfg(grid_roll=6, grid_face=8)
    geo = GearGeometry.from_config(cfg)
    fe_build.clear_memory()
    comp = fe_build.fe_compliance(geo, 24, 16, cfg.fe, folder=folder)
    return cfg, geo, comp, folder


def _box_mesh(length, h, n_xy, n_z):
    """A straight h x h x length bar: structured triangles extruded without twist."""
    x = np.linspace(-h / 2, h / 2, n_xy + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    xy = np.vstack([X.ravel(), Y.ravel()])
    idx = np.arange(xy.shape[1]).reshape(n_xy + 1, n_xy + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), \
        idx[:-1, 1:].ravel()
    tri = np.hstack([np.vstack([a, b, c]), np.vstack([a, c, d])])
    pts, cells = _extrude(xy, tri, np.linspace(0.0, length, n_z + 1), 0.0)
    return SegmentMesh(0, pts, cells, 1.0, 1.0, 0.0, length, np.array([0.0, 1.0]),
                       np.zeros(2))


def test_p2_cantilever_matches_timoshenko_beam():
    """A clamped 4 x 4 x 40 mm steel bar with an end load P spread over the end section:
    the axis deflection at 3/4 of the length against Timoshenko's beam
    P z²(3L − z)/(6EI) + P z/(κGA), κ = 10(1+ν)/(12+11ν). Tolerance 3 %: the 3D
    clamp's warping restraint and the load's Saint-Venant zone are O(h/L) = 10 % of the
    shear term, i.e. ~0.5 % of the total; the P2 discretisation error is below 1 %."""
    L, h, E, nu, P = 0.04, 0.004, 210e9, 0.3, 100.0
    mesh = _box_mesh(L, h, 3, 16)
    model = elastic_model(mesh, E, nu, fixed=lambda x: x[2] < 1e-12)
    g = (np.arange(5) + 0.5) / 5 * h - h / 2
    gx, gy = np.meshgrid(g, g)
    pts = np.vstack([gx.ravel(), gy.ravel(), np.full(gx.size, L * (1 - 1e-9))])
    load = model.probe(pts, np.tile([[0.0], [1.0], [0.0]], (1, gx.size)))
    u = model.solve(np.asarray(load.sum(axis=0)).ravel() * P / gx.size)
    z = 0.75 * L
    resp = model.probe(np.array([[0.0], [0.0], [z]]), np.array([[0.0], [1.0], [0.0]]))
    I, A, G = h ** 4 / 12, h * h, E / (2 * (1 + nu))
    kappa = 10 * (1 + nu) / (12 + 11 * nu)
    expected = P * z ** 2 * (3 * L - z) / (6 * E * I) + P * z / (kappa * G * A)
    assert float((resp @ u)[0]) == pytest.approx(expected, rel=0.03)


def test_segment_mesh_is_conforming_and_twisted():
    """Every interior triangle of the extruded mesh is shared by exactly two tetrahedra
    (conforming split); the middle layer is the section rotated by θ = σ z tan β / r_p
    (exact: the same rotation formula, to 1e-12 m)."""
    geo = GearGeometry.from_config(load_config())
    mn = geo.normal_module
    m = segment_mesh(geo, 0, MeshSizes(1.0 * mn, 4 * mn, 4 * mn, 4 * mn))
    faces = np.sort(np.vstack([m.cells[[0, 1, 2]].T, m.cells[[0, 1, 3]].T,
                               m.cells[[0, 2, 3]].T, m.cells[[1, 2, 3]].T]), axis=1)
    _, counts = np.unique(faces, axis=0, return_counts=True)
    assert counts.max() == 2
    vol = np.abs(np.einsum("ij,ij->j", np.cross((m.points[:, m.cells[1]] -
                                                  m.points[:, m.cells[0]]).T,
                                                 (m.points[:, m.cells[2]] -
                                                  m.points[:, m.cells[0]]).T).T,
                           m.points[:, m.cells[3]] - m.points[:, m.cells[0]])) / 6
    assert vol.min() > 0
    assert m.twist_rate == pytest.approx(-math.tan(geo.pair.helix_angle) /
                                         geo.pitch_radius[0], rel=1e-12)


def test_fe_compliance_symmetric_psd_and_near_slice(coarse):
    """The FE cell compliance is symmetric and positive semi-definite on every mesh
    position (eigenvalues >= −1e-12 of the largest) with positive diagonal, and its mean
    diagonal is within a factor 1.6 of the independent slice model's (the two differ in
    the foundation and face coupling the issue asks to check; docs/fe-compliance.md
    gives the measured ratios)."""
    cfg, geo, comp, _ = coarse
    slice_comp = GearPair(load_config(), geo).with_discretisation(24, 16).compliance
    for p in range(comp.n_positions):
        m = comp.mask[p]
        C = comp.C[p][np.ix_(m, m)]
        assert np.allclose(C, C.T, rtol=0, atol=1e-12 * np.abs(C).max())
        w = np.linalg.eigvalsh(C)
        assert w.min() >= -1e-12 * w.max()
        assert np.all(np.diag(C) > 0)
    ratio = comp.C[comp.mask[:, :, None] & np.eye(comp.max_cells, dtype=bool)].mean() / \
        slice_comp.C[slice_comp.mask[:, :, None] & np.eye(comp.max_cells, dtype=bool)].mean()
    assert 1 / 1.6 < ratio < 1.6


def test_fe_ltca_through_pair_and_tvms(coarse):
    """``ltca.compliance: fe`` makes GearPair's LTCA and TVMS use the FE compliance: the
    mean mesh stiffness at 250 N m lies within ±40 % of the slice model's (a sanity band
    around a second, independent model; the measured ratio is in docs/fe-compliance.md)
    and the load balances the torque (the LTCA's own check, 1e-6 relative)."""
    cfg, geo, comp, _ = coarse
    pair = GearPair(cfg, geo, comp)
    assert "gear0_fe" in pair.compliance.components
    k_fe = pair.tvms(cfg.scheme("unmodified")).stiffness(250.0).mean()
    slice_pair = GearPair(load_config(), geo).with_discretisation(24, 16)
    k_sl = slice_pair.tvms(cfg.scheme("unmodified")).stiffness(250.0).mean()
    assert 0.6 < k_fe / k_sl < 1.4


def test_rim_coupling_couples_adjacent_pairs_only(coarse):
    """``fe_mesh.rim_coupling`` (default on): the same cached matrices serve both (no
    rebuild); coupled, C is symmetric PSD and nonzero only within a tooth pair and between
    adjacent pairs (j, j+1); uncoupled, only within a pair; and the coupled mesh stiffness
    is lower (the neighbours' response adds compliance: the FE's rim rotates with the
    loaded tooth). The reciprocity of the +p / −p estimates is reported (docs give its
    size per segment width)."""
    cfg, geo, coupled, folder = coarse
    assert cfg.fe.rim_coupling
    fe_u = dataclasses.replace(cfg.fe, rim_coupling=False)
    uncoupled = fe_build.fe_compliance(geo, 24, 16, fe_u, folder=folder)
    assert uncoupled.components["gear0_fe"]["source"] in ("memory", "disk")
    far = np.abs(coupled.pair[:, :, None] - coupled.pair[:, None, :])
    for p in range(coupled.n_positions):
        m = coupled.mask[p]
        mm = m[:, None] & m[None, :]
        C = coupled.C[p][np.ix_(m, m)]
        assert np.allclose(C, C.T, rtol=0, atol=1e-12 * np.abs(C).max())
        assert np.linalg.eigvalsh(C).min() >= -1e-12 * np.abs(C).max()
        assert np.all(coupled.C[p][(far[p] >= 2) & mm] == 0.0)
        assert np.all(uncoupled.C[p][(far[p] >= 1) & mm] == 0.0)
    k_c = GearPair(cfg, geo, coupled).tvms(cfg.scheme("unmodified")).stiffness(250.0).mean()
    k_u = GearPair(dataclasses.replace(cfg, fe=fe_u), geo, uncoupled).tvms(
        cfg.scheme("unmodified")).stiffness(250.0).mean()
    assert k_c < k_u
    assert 0.0 <= coupled.components["gear0_fe"]["reciprocity"] < 1.0


def test_twin_plant_uses_the_fe_compliance(coarse, tmp_path, monkeypatch):
    """The twin's plant (gear_dynamics' core) builds its pair from its config file: with
    ``ltca.compliance: fe`` it reads the FE influence from the cache (no rebuild) and its
    TVMS is the FE pair's (same numbers to 1e-12: the same cached matrices)."""
    from gear_twin.core.rig.plant import DynamicsPlant, ModelSettings
    cfg, geo, comp, folder = coarse
    monkeypatch.setenv("GEAR_TWIN_CACHE", str(folder))
    f = cfg.fe
    cfg_file = tmp_path / "fe.yaml"
    cfg_file.write_text(
        "ltca: {compliance: fe, positions_per_mesh_cycle: 24, points_per_contact_line: 16}\n"
        f"fe_mesh: {{flank_size_modules: {f.flank_size}, body_size_modules: {f.body_size}, "
        f"layer_size_modules: {f.layer_size}, grid_roll: {f.grid_roll}, "
        f"grid_face: {f.grid_face}, segment_teeth: {f.segment_teeth}}}\n")
    fe_build.clear_memory()
    plant = DynamicsPlant(load_config())
    plant.set_model(ModelSettings(steps_per_mesh=48, config=load_config(cfg_file)))
    plant.set_modification("scheme4")
    plant.set_gratings()
    plant.set_operating_point(250.0, 1000.0)
    plant.apply()
    assert plant.pair.compliance.components["gear0_fe"]["source"] == "disk"
    expected = GearPair(cfg, geo, comp).tvms(cfg.scheme("scheme4")).stiffness(250.0)
    assert np.allclose(plant.tvms.stiffness(250.0), expected, rtol=1e-12)


def test_cache_hit_stale_and_corrupt_are_rebuilt(coarse, tmp_path):
    """A second build reads the same G from disk; a file built with other settings is
    reported stale in ONE line and rebuilt (never used); a corrupt file likewise."""
    cfg, geo, comp, folder = coarse
    fe_build.clear_memory()
    again = fe_build.gear_influence(geo, 0, cfg.fe, folder=folder)
    assert again.source == "disk"
    fe_build.clear_memory()
    lines = []
    other = dataclasses.replace(cfg.fe, grid_roll=4, grid_face=4, **COARSEST)
    status, path, _ = fe_build.cache_status(geo, 0, other, folder=folder)
    assert status == "stale"
    rebuilt = fe_build.gear_influence(geo, 0, other, folder=folder, progress=lines.append)
    assert rebuilt.source == "built" and rebuilt.G.shape == (16, 16)
    assert sum("stale" in line for line in lines) == 1 and path in lines[0]
    with open(path, "wb") as fh:
        fh.write(b"not a zip file")
    assert fe_build.cache_status(geo, 0, other, folder=folder)[0] == "corrupt"
    fe_build.clear_memory()
    lines.clear()
    fe_build.gear_influence(geo, 0, other, folder=folder, progress=lines.append)
    assert sum("corrupt" in line for line in lines) == 1
    assert fe_build.cache_status(geo, 0, other, folder=folder)[0] == "ok"


def test_cache_folder_from_environment(monkeypatch, tmp_path):
    """GEAR_TWIN_CACHE overrides XDG_CACHE_HOME, which overrides ~/.cache."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    monkeypatch.delenv("GEAR_TWIN_CACHE", raising=False)
    assert cache.cache_dir() == tmp_path / "xdg" / "gear_twin"
    monkeypatch.setenv("GEAR_TWIN_CACHE", str(tmp_path / "own"))
    assert cache.cache_dir() == tmp_path / "own"


def test_config_key_and_bad_values():
    """ltca.compliance parses slice | fe; anything else names the dotted key."""
    cfg = load_config()
    assert cfg.fe.compliance == "slice"
    assert config_with(cfg, {"ltca": {"compliance": "fe"}}).fe.compliance == "fe"
    with pytest.raises(ConfigError, match=r"ltca\.compliance"):
        config_with(cfg, {"ltca": {"compliance": "plate"}})
    with pytest.raises(ConfigError, match=r"fe_mesh\.flank_size_modules"):
        config_with(cfg, {"fe_mesh": {"flank_size_modules": 0.0}})


def test_unmeshable_geometry_is_one_line():
    """A rim cut below the centre (rim depth > root radius) is refused in one line
    naming the quantity; so are a zero element size and an even segment."""
    geo = GearGeometry.from_config(load_config())
    mn = geo.normal_module
    with pytest.raises(GearTwinError, match="fe rim radius of gear 0") as e:
        segment_mesh(geo, 0, MeshSizes(mn, 3 * mn, 3 * mn, 40 * mn))
    assert "\n" not in str(e.value)
    with pytest.raises(GearTwinError, match="fe flank_size"):
        segment_mesh(geo, 0, MeshSizes(0.0, 3 * mn, 3 * mn, 4 * mn))
    with pytest.raises(GearTwinError, match="fe segment teeth = 4: must be odd"):
        segment_mesh(geo, 0, MeshSizes(mn, 3 * mn, 3 * mn, 4 * mn, teeth=4))


def test_gmsh_failure_is_one_line(monkeypatch):
    """When gmsh itself fails (here: its mesher raising as it does on crossing curves),
    the error is one GearTwinError line naming the gear and gmsh's first message line."""
    import gmsh

    def refuse(dim=3):
        raise Exception("Invalid boundary mesh (overlapping facets)\nmore detail")
    monkeypatch.setattr(gmsh.model.mesh, "generate", refuse)
    geo = GearGeometry.from_config(load_config())
    mn = geo.normal_module
    with pytest.raises(GearTwinError) as e:
        segment_mesh(geo, 1, MeshSizes(mn, 3 * mn, 3 * mn, 4 * mn))
    assert str(e.value) == ("fe mesh of gear 1: gmsh cannot mesh the tooth section "
                            "(Invalid boundary mesh (overlapping facets))")


def test_cli_status_build_and_error(tmp_path, capsys):
    """`gear-twin fe-compliance` reports missing, `--build` builds (progress on stderr),
    then reports ok; an unmeshable config is one line `gear-twin: error:`, exit 2."""
    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text("fe_mesh: {flank_size_modules: 1.2, body_size_modules: 4.0, "
                        "layer_size_modules: 4.0, grid_roll: 4, grid_face: 6, "
                        "segment_teeth: 3}\n")
    base = ["fe-compliance", "--config", str(cfg_file), "--cache", str(tmp_path / "c")]
    assert main(base + ["--json"]) == 0
    assert '"missing"' in capsys.readouterr().out
    assert main(base + ["--build"]) == 0
    out = capsys.readouterr()
    assert "load columns" in out.err and "FE / slice" in out.out
    assert main(base + ["--json"]) == 0
    assert '"ok"' in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text("fe_mesh: {rim_depth_modules: 40}\n")
    assert main(["fe-compliance", "--build", "--config", str(bad), "--cache",
                 str(tmp_path / "fresh")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gear-twin: error: fe rim radius")
    assert main(base + ["--build", "--refine", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["gear-twin: error: --refine 0.0: must be in [0.5, 2] (the tetrahedra grow "
                   "as F^3)"]


@pytest.mark.slow
def test_fine_mesh_default_pair(tmp_path):
    """The embedded config's element sizes on the three-tooth segment of the convergence
    study (docs/fe-compliance.md): the TVMS mean at refine 1.0 within 3 % of refine 1.4
    (measured difference: see the convergence table; 3 % is its bound with margin)."""
    base = load_config()
    fe = dataclasses.replace(base.fe, compliance="fe", segment_teeth=3, rim_coupling=False)
    cfg = dataclasses.replace(base, fe=fe)
    geo = GearGeometry.from_config(cfg)
    k = []
    for f in (1.0, 1.4):
        comp = fe_build.fe_compliance(geo, 48, 24, cfg.fe, refine=f, folder=tmp_path)
        k.append(GearPair(cfg, geo, comp).tvms(cfg.scheme("unmodified")).stiffness(250.0)
                 .mean())
    assert k[0] == pytest.approx(k[1], rel=0.03)


def test_clamp_depth_default_is_the_same_in_config_and_model():
    """The embedded ``fe_mesh.rim_depth_modules`` is the FeConfig default (the clamp depth
    of the convergence study, docs/fe-compliance.md): one value, two places."""
    from gear_twin.config.schema import FeConfig
    assert load_config().fe.rim_depth == FeConfig().rim_depth


@pytest.mark.slow
def test_clamp_depth_is_converged(tmp_path, monkeypatch):
    """The clamp-depth study's criterion on the spur pair (docs/fe-compliance.md, "Clamp
    depth"): with the rim cut two modules deeper than the embedded default, the FE
    single-pair and mesh-mean stiffness at 250 N·m change by at most 1 % (the study's
    ≤ 1 % rule; measured in the table there)."""
    from gear_twin.benchmarks.fe import spur_check
    d = load_config().fe.rim_depth
    k = []
    for depth in (d, d + 2.0):
        monkeypatch.setenv("GEAR_TWIN_CACHE", str(tmp_path / f"d{depth:g}"))
        fe_build.clear_memory()
        k.append(spur_check(250.0, {"rim_depth": depth})["fe"])
    for key in ("single_pair_N_per_mm_um", "mesh_mean_N_per_mm_um"):
        assert k[1][key] == pytest.approx(k[0][key], rel=0.01), key
