"""Config loader: the embedded default and bad inputs that must fail with one line naming
the key (issue 2: at least ten kinds; the reliability suite extends the table)."""
import pytest

from gear_twin.config.loader import load_config
from gear_twin.core.admissible import checked
from gear_twin.errors import ConfigError
from reliability_helpers import run_cli


def test_default_matches_table2():
    cfg = load_config()
    p = cfg.pair
    assert p.teeth == (22, 59)
    assert p.normal_module == pytest.approx(2e-3)
    assert p.face_width == pytest.approx((33e-3, 31.5e-3))
    assert p.profile_shift == (0.4578, -0.31)
    assert cfg.material.youngs_modulus == pytest.approx(210e9)
    assert [s.name for s in cfg.schemes] == ["scheme1", "scheme2", "scheme3", "scheme4"]
    assert cfg.scheme("scheme1").a == pytest.approx(1.048e-2)
    assert cfg.operating.loads == (100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0)
    assert sum(cfg.operating.weights) == pytest.approx(1.0)
    assert cfg.lte_experiment.speed_rpm == 14.0
    assert cfg.supports.radial == (8.08e8, 3.98e8)


def test_partial_user_file_is_merged(tmp_path):
    f = tmp_path / "spur.yaml"
    f.write_text("gear_pair:\n  helix_angle_deg: 0.0\n")
    cfg = load_config(f)
    assert cfg.pair.helix_angle == 0.0 and cfg.pair.teeth == (22, 59)


BAD = [
    # (yaml text, substring that must be in the one-line message)
    ("gear_pair:\n  helix_angle_deg: 95\n", "gear_pair.helix_angle_deg = 95.0"),
    ("gear_pair:\n  helix_angel_deg: 30\n", "did you mean 'helix_angle_deg'"),
    ("gear_pair:\n  teeth: [22]\n", "gear_pair.teeth"),
    ("gear_pair:\n  teeth: [22.5, 59]\n", "gear_pair.teeth[0] = 22.5: must be an integer"),
    ("gear_pair:\n  normal_module_mm: -2\n", "gear_pair.normal_module_mm = -2.0"),
    ("gear_pair:\n  face_width_mm: [0, 31.5]\n", "gear_pair.face_width_mm[0] = 0.0"),
    ("gear_pair:\n  normal_module_mm: abc\n", "gear_pair.normal_module_mm = 'abc': must be a number"),
    ("gear_pair:\n  profile_shift: [-0.9, -0.31]\n", "gear_pair.profile_shift[0] = -0.9"),
    ("gear_pair:\n  tip_diameter_mm: [60.5, 141.9]\n", "gear_pair.tip_diameter_mm[0] = 60.5: the pinion tooth is pointed"),
    ("gear_pair:\n  helix_angle_deg: 0\n  tip_diameter_mm: [47.5, 119.5]\n", "total contact ratio 0.958 < 1"),
    ("gear_pair:\n  profile_shift: [1.4, 1.4]\n", "interference"),
    ("gear_pair:\n  teeth: [8, 59]\n  profile_shift: [0, 0]\n  helix_angle_deg: 0\n", "gear_pair.profile_shift[0] = 0: the pinion is undercut"),
    ("gear_pair:\n  hand: [right, right]\n", "gear_pair.hand"),
    ("material:\n  poisson_ratio: 0.7\n", "material.poisson_ratio = 0.7"),
    ("material:\n  youngs_modulus_GPa: .nan\n", "material.youngs_modulus_GPa = nan: must be finite"),
    ("operating:\n  loads_Nm: []\n", "operating.loads_Nm = []: must not be empty"),
    ("operating:\n  weights: [1, 2]\n", "operating.weights"),
    ("dynamics:\n  helix_projection: paper\n", "dynamics.helix_projection = 'paper'"),
    ("ltca:\n  fit_loads_Nm: [100, 100, 400]\n", "ltca.fit_loads_Nm"),
    ("lte_experiment:\n  scheme: schem1\n", "did you mean 'scheme1'"),
    ("modification:\n  bounds:\n    crown_um: [10, 5]\n", "modification.bounds.crown_um"),
    ("foo: 1\n", "foo: unknown key"),
    ("gear_pair: [1, 2]\n", "gear_pair = [1, 2]: must be a mapping"),
    ("gear_pair:\n  teeth: [22, 59\n", "not valid YAML"),
    ("- just\n- a list\n", "top level must be a mapping"),
]


@pytest.mark.parametrize("text,expected", BAD, ids=[b[1][:40] for b in BAD])
def test_bad_config_one_line_naming_key(tmp_path, text, expected):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError) as err:
        checked(load_config(f))   # the schema (loader), then the physics (core)
    msg = str(err.value)
    assert expected in msg, msg
    assert "\n" not in msg


def test_missing_file_and_cli_exit_status(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("gear_pair:\n  helix_angle_deg: 95\n")
    # in this process (reliability_helpers.run_cli, as the console script runs main); a
    # real process's status and stderr are the same: test_reliability_cli.py's
    # test_subprocess_and_in_process_agree and test_unreadable_config_file_subprocess
    proc = run_cli(["geometry", "--config", bad])
    assert proc.rc == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert lines == ["gear-twin: error: gear_pair.helix_angle_deg = 95.0: must be in [0, 45] deg"]


def test_parsed_config_cache_is_keyed_by_the_bytes_and_hands_out_copies(tmp_path,
                                                                         default_config_path):
    """The reader keeps successful parses by the SHA-256 of the file's bytes: a second
    read of the same bytes (another path too) equals PyYAML's own safe_load of the text
    (an independent parse) and is a fresh object each time (changing it changes no later
    read); a file rewritten with other bytes is parsed afresh; a refusal is repeated on
    every read (never kept), as are the checks on the path."""
    import yaml

    from gear_twin.config.yaml_safe import read_config_yaml

    text = default_config_path.read_text(encoding="utf-8")
    copy_path = tmp_path / "same.yaml"
    copy_path.write_text(text, encoding="utf-8")
    first = read_config_yaml(default_config_path)
    second = read_config_yaml(copy_path)
    assert first == second == yaml.safe_load(text)
    assert second is not first and second["gear_pair"] is not first["gear_pair"]
    second["gear_pair"]["teeth"] = [1, 2]
    assert read_config_yaml(copy_path) == yaml.safe_load(text)
    copy_path.write_text(text.replace("helix_angle_deg:", "helix_angle_deg: 14 #", 1),
                         encoding="utf-8")
    changed = read_config_yaml(copy_path)
    assert changed["gear_pair"]["helix_angle_deg"] == 14
    dup = tmp_path / "dup.yaml"
    dup.write_text("a: 1\na: 2\n")
    for _ in range(2):
        with pytest.raises(ConfigError, match="duplicate key 'a'"):
            read_config_yaml(dup)
    dup.unlink()
    with pytest.raises(ConfigError, match="does not exist"):
        read_config_yaml(dup)
