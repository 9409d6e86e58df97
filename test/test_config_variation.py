"""A config varied in code (config.variation.with_section) and the core's admissibility
check (core.admissible.check) against the loader as the independent reference: the same
change through the YAML route (load_config with overrides) gives the same section and,
for a bad value, the same one-line message (exact equality: one rule, two routes)."""
import dataclasses

import pytest

from gear_twin.config.loader import load_config
from gear_twin.config.schema import ComplianceOptions
from gear_twin.config.variation import with_section
from gear_twin.core.admissible import check, checked
from gear_twin.core.pair import GearPair
from gear_twin.errors import ConfigError, GearTwinError

#: (section, SI change, the same change as YAML overrides)
GOOD = [
    ("dynamics", {"mesh_damping_ratio": 0.05}, {"dynamics": {"mesh_damping_ratio": 0.05}}),
    ("dynamics", {"helix_projection": "reference"},
     {"dynamics": {"helix_projection": "reference"}}),
    ("supports", {"damping_ratio": 0.2}, {"supports": {"damping_ratio": 0.2}}),
    ("supports", {"tilt": (1e6, 2e6)}, {"supports": {"tilt_Nm_per_rad": [1e6, 2e6]}}),
    ("ltca", {"fit_loads": (50.0, 200.0, 800.0)}, {"ltca": {"fit_loads_Nm": [50, 200, 800]}}),
    ("fe", {"compliance": "fe"}, {"ltca": {"compliance": "fe"}}),
]
BAD = [
    ("dynamics", {"mesh_damping_ratio": 1.5}, {"dynamics": {"mesh_damping_ratio": 1.5}}),
    ("dynamics", {"helix_projection": "paper"}, {"dynamics": {"helix_projection": "paper"}}),
    ("supports", {"damping_ratio": float("nan")}, {"supports": {"damping_ratio": float("nan")}}),
    ("supports", {"tilt": (1e6, 2e13)}, {"supports": {"tilt_Nm_per_rad": [1e6, 2e13]}}),
    ("ltca", {"fit_loads": (1e-300, 1.0, 2.0)}, {"ltca": {"fit_loads_Nm": [1e-300, 1.0, 2.0]}}),
    ("ltca", {"fit_loads": (100.0, 100.0, 400.0)},
     {"ltca": {"fit_loads_Nm": [100.0, 100.0, 400.0]}}),
    ("ltca", {"fit_loads": (100.0, 100.00000000000001, 100.00000000000003)},
     {"ltca": {"fit_loads_Nm": [100.0, 100.00000000000001, 100.00000000000003]}}),
    ("fe", {"compliance": "beam"}, {"ltca": {"compliance": "beam"}}),
]


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.mark.parametrize("section,change,yaml_over", GOOD, ids=[str(g[1]) for g in GOOD])
def test_a_varied_section_equals_the_loaded_one(cfg, section, change, yaml_over):
    """with_section gives the section load_config gives for the same value (exact: the
    same floats), and leaves every other section as it was."""
    varied = with_section(cfg, section, **change)
    loaded = load_config(overrides=yaml_over)
    assert getattr(varied, section) == getattr(loaded, section)
    for f in dataclasses.fields(cfg):
        if f.name not in (section, "raw"):
            assert getattr(varied, f.name) == getattr(cfg, f.name), f.name


@pytest.mark.parametrize("section,change,yaml_over", BAD, ids=[str(b[1]) for b in BAD])
def test_a_bad_variation_is_the_loaders_one_line_error(cfg, section, change, yaml_over):
    with pytest.raises(ConfigError) as loaded:
        load_config(overrides=yaml_over)
    with pytest.raises(ConfigError) as varied:
        with_section(cfg, section, **change)
    assert str(varied.value) == str(loaded.value)
    assert "\n" not in str(varied.value)


def test_only_known_sections_vary(cfg):
    with pytest.raises(ConfigError, match=r"^section = 'pair': not variable in code"):
        with_section(cfg, "pair", teeth=(20, 60))


def test_the_section_is_the_compliance_options(cfg):
    """The slice_compliance section is a ComplianceOptions (one class); a bad option is
    refused with the option's name by the dataclass, with the dotted key by the loader,
    with the same reason."""
    assert type(cfg.slice_compliance) is ComplianceOptions
    assert cfg.slice_compliance == ComplianceOptions()
    for key, value in (("rim_coupling", 0.6), ("solid_blank_hf", 9.0),
                       ("beam_compliance_factor", 0.0), ("coupling_length_factor", 0.0),
                       ("coupling_length_factor", 101.0), ("section", "oblique")):
        with pytest.raises(GearTwinError) as direct:
            ComplianceOptions(**{key: value})
        with pytest.raises(ConfigError) as loaded:
            load_config(overrides={"slice_compliance": {key: value}})
        assert str(loaded.value) == f"slice_compliance.{direct.value}", key


SAINSOT = {"gear_pair": {"teeth": [60, 350], "profile_shift": [0, 0]}}


def test_admissibility_is_the_cores_and_every_pair_asks_it():
    """The loader reads a pair the models cannot compute (schema only); the core refuses
    it, once per entry: check / checked and GearPair give the same one-line message, and
    an admissible config is memoised (the same geometry object)."""
    bad = load_config(overrides=SAINSOT)
    with pytest.raises(ConfigError) as via_check:
        check(bad)
    with pytest.raises(ConfigError) as via_pair:
        GearPair(bad)
    assert str(via_check.value).startswith("gear_pair.teeth = [60, 350]: ")
    assert "Sainsot" in str(via_check.value) and "\n" not in str(via_check.value)
    assert str(via_pair.value) == str(via_check.value)
    good = load_config()
    assert checked(good) is good
    assert check(good) is check(load_config())
