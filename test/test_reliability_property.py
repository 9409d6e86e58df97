"""Reliability (issue 7, part 1): property-based tests of the input parsers.

Whatever a user feeds the config loader, the CSV importer or the command-line list
parsers, the only exception allowed out is the project's own one-line error
(:class:`gear_twin.errors.GearTwinError` and its subclasses ConfigError / DataError),
with a message of exactly one line. Success is fine too (and then the result must be
sane: finite numbers, increasing time).

Bounded for the default suite: 100-200 examples each, no deadline (first calls pay
imports), a few seconds per test. ``HYPOTHESIS_PROFILE=thorough`` (env) runs 10x more.
"""
from __future__ import annotations

import contextlib
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gear_twin.errors import GearTwinError
from reliability_helpers import csv_texts, mutate, paths_of, yaml_scalars, yaml_trees

_SCALE = 10 if os.environ.get("HYPOTHESIS_PROFILE") == "thorough" else 1
FAST = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                  HealthCheck.data_too_large])

_DEFAULT_TEXT = None


def _default_tree() -> dict:
    global _DEFAULT_TEXT
    from gear_twin.config.loader import default_config_path
    if _DEFAULT_TEXT is None:
        _DEFAULT_TEXT = Path(default_config_path()).read_text()
    return yaml.safe_load(_DEFAULT_TEXT)


def _one_line(exc: BaseException) -> None:
    msg = str(exc)
    assert msg and "\n" not in msg, repr(msg)


@contextlib.contextmanager
def _tmpdir():
    with tempfile.TemporaryDirectory(prefix="gt-rel-") as d:
        yield Path(d)


def _load_text(text: str):
    from gear_twin.config.loader import load_config
    with _tmpdir() as d:
        f = d / "user.yaml"
        f.write_text(text, encoding="utf-8")
        return load_config(f)


def _check_loader(text: str) -> None:
    try:
        cfg = _load_text(text)
    except GearTwinError as exc:
        _one_line(exc)
    else:   # accepted: the result is a consistent config
        from gear_twin.core.geometry import GearGeometry
        geo = GearGeometry.from_config(cfg)
        assert all(math.isfinite(x) for x in (cfg.pair.normal_module, cfg.pair.helix_angle))
        assert geo is not None


# --------------------------------------------------------------------------- loader
@settings(max_examples=120 * _SCALE, **FAST)
@given(tree=yaml_trees())
def test_loader_random_yaml_trees(tree):
    """A random YAML tree as the user file: ConfigError (one line) or a valid config."""
    _check_loader(yaml.safe_dump(tree, allow_unicode=True))


@settings(max_examples=80 * _SCALE, **FAST)
@given(text=st.text(max_size=200))
@example(text="gear_pair: " + "[" * 3000)
@example(text="\x00\x01")
@example(text="&a [*a]")
@example(text="gear_pair: {teeth: [22, 59], teeth: [1, 2]}")
def test_loader_random_text(text):
    """Arbitrary text as the user file (mostly not YAML at all): ConfigError or success."""
    _check_loader(text)


@st.composite
def _mutations(draw):
    tree = _default_tree()
    paths = paths_of(tree)
    path = draw(st.sampled_from(paths))
    kind = draw(st.sampled_from(["set", "set", "set", "delete", "wrap", "add"]))
    if not path and kind == "delete":
        kind = "set"
    value = draw(st.one_of(yaml_scalars(), yaml_trees(max_leaves=4)))
    return mutate(tree, path, kind, value)


@settings(max_examples=100 * _SCALE, **FAST)
@given(tree=_mutations())
def test_loader_mutated_default_as_user_file(tree):
    """The default with one node replaced / deleted / wrapped / extended, as a user file
    merged over the default: ConfigError (one line) or a valid config."""
    _check_loader(yaml.safe_dump(tree, allow_unicode=True))


@settings(max_examples=100 * _SCALE, **FAST)
@given(tree=_mutations())
def test_loader_mutated_embedded_default(tree):
    """The same mutations applied to the embedded default itself (GEAR_TWIN_CONFIG_DIR
    points at the mutated copy), so deleted keys are really missing: ConfigError naming
    the key, or a valid config."""
    from gear_twin.config.loader import load_config
    from gear_twin.runtime.resources import CONFIG_DIR_VAR

    with _tmpdir() as d:
        (d / "bev_input_stage.yaml").write_text(yaml.safe_dump(tree, allow_unicode=True))
        old = os.environ.get(CONFIG_DIR_VAR)
        os.environ[CONFIG_DIR_VAR] = str(d)
        try:
            try:
                load_config()
            except GearTwinError as exc:
                _one_line(exc)
        finally:
            if old is None:
                os.environ.pop(CONFIG_DIR_VAR, None)
            else:
                os.environ[CONFIG_DIR_VAR] = old


def test_mutation_strategy_reaches_missing_keys():
    """The deletion mutation of the embedded default really produces 'is missing'
    errors (the strategy is not vacuous)."""
    from gear_twin.config.loader import load_config
    from gear_twin.errors import ConfigError
    from gear_twin.runtime.resources import CONFIG_DIR_VAR

    tree = mutate(_default_tree(), ("gear_pair", "teeth"), "delete", None)
    with _tmpdir() as d:
        (d / "bev_input_stage.yaml").write_text(yaml.safe_dump(tree))
        old = os.environ.get(CONFIG_DIR_VAR)
        os.environ[CONFIG_DIR_VAR] = str(d)
        try:
            with pytest.raises(ConfigError, match=r"^gear_pair\.teeth is missing$"):
                load_config()
        finally:
            if old is None:
                os.environ.pop(CONFIG_DIR_VAR, None)
            else:
                os.environ[CONFIG_DIR_VAR] = old


# --------------------------------------------------------------------------- CSV importer
def _read(d: Path, text: str, unit):
    from gear_twin.io.csv_import import read_csv
    f = d / "log.csv"
    f.write_text(text, encoding="utf-8")
    return read_csv(f, angle_unit=unit, time_unit="s" if unit else None)


@settings(max_examples=200 * _SCALE, **FAST)
@given(text=csv_texts(), unit=st.sampled_from([None, "deg", "rad", "rev"]))
@example(text="time,pinion,gear\n0,0,0\n1,1,1\n", unit=None)
@example(text="time,pinion,gear\n0,0,0\n0,1,1\n", unit="deg")
@example(text="# units: time=s pinion=deg gear=deg\ntime,pinion,gear\n0,0,0\n1,nan,1\n",
         unit=None)
def test_csv_importer_random_text(text, unit):
    """Random CSV text: DataError / GearTwinError (one line) or a log with finite values
    and strictly increasing time."""
    with _tmpdir() as d:
        try:
            log = _read(d, text, unit)
        except GearTwinError as exc:
            _one_line(exc)
            return
        assert log.n >= 2
        assert np.all(np.diff(log.time_s) > 0)
        for a in (log.time_s, log.pinion_rad, log.gear_rad):
            assert np.all(np.isfinite(a))


@settings(max_examples=120 * _SCALE, **FAST)
@given(text=csv_texts(), unit=st.sampled_from([None, "deg", "rad", "rev"]))
@example(text="pinion,gear,time\n0.004,0.0,-1.0\n0.008,0.0,0.0\n0.012,0.0,1.0", unit="deg")
@example(text="pinion,gear,time\n0.004,0.0,-7.8e-282\n0.008,0.0,0.0\n0.012,0.0,2.1e-109",
         unit="deg")
def test_csv_import_then_bag_random_text(text, unit):
    """What read_csv accepts, write_bag (gear-twin import-csv) writes - or refuses with a
    DataError / GearTwinError (one line): never another exception."""
    from gear_twin.io.csv_import import with_teeth
    from gear_twin.io.measured_bag import write_bag

    with _tmpdir() as d:
        try:
            log = _read(d, text, unit)
        except GearTwinError:
            return
        if log.teeth is None:
            log = with_teeth(log, (22, 59))
        try:
            write_bag(log, d / "bag")
        except GearTwinError as exc:
            _one_line(exc)


@settings(max_examples=100 * _SCALE, **FAST)
@given(blob=st.binary(max_size=300))
def test_csv_importer_random_bytes(blob):
    """Random bytes as a CSV file (not UTF-8, NUL bytes, ...): only DataError or success."""
    from gear_twin.io.csv_import import read_csv

    with _tmpdir() as d:
        f = d / "log.csv"
        f.write_bytes(blob)
        try:
            read_csv(f, time_unit="s", angle_unit="deg")
        except GearTwinError as exc:
            _one_line(exc)


# --------------------------------------------------------------------------- CLI lists
_TOKENS = st.sampled_from(["100", "400", "50", "0", "-5", "1e400", "inf", "-inf", "nan",
                           "1e-9", "2.5", "abc", "", " "])
_LIST_TEXT = st.one_of(
    st.lists(_TOKENS, min_size=1, max_size=4).map(",".join),
    st.lists(_TOKENS, min_size=1, max_size=4).map(":".join),
    st.text(alphabet="0123456789.:,-+eEinfa ", max_size=14))


def _check_list(parse, text):
    try:
        vals = parse(text)
    except GearTwinError as exc:
        _one_line(exc)
        return
    assert vals and all(math.isfinite(v) for v in vals), (text, vals)


@settings(max_examples=150 * _SCALE, **FAST)
@given(text=_LIST_TEXT, which=st.sampled_from(["loads", "speeds_rpm"]))
@example(text="100:inf:50", which="loads")
def test_options_conditions(text, which):
    """``--loads`` / ``--speeds-rpm`` of dynamics / optimize / schemes, through
    ``conditions_from_args`` (parse_list + make_conditions, what the commands call):
    GearTwinError (one line) or working conditions with finite positive values."""
    import argparse

    from gear_twin.cli.options import conditions_from_args
    from gear_twin.config.loader import load_config

    cfg = _cfg_cache.get("cfg") or _cfg_cache.setdefault("cfg", load_config())
    ns = argparse.Namespace(loads=None, speeds_rpm=None, weights=None)
    setattr(ns, which, text)
    try:
        conds = conditions_from_args(ns, cfg)
    except GearTwinError as exc:
        _one_line(exc)
        return
    for c in conds:
        assert math.isfinite(c.torque_Nm) and c.torque_Nm > 0, (text, c)
        assert math.isfinite(c.speed_rpm) and c.speed_rpm > 0, (text, c)


_cfg_cache: dict = {}


@settings(max_examples=150 * _SCALE, **FAST)
@given(text=_LIST_TEXT)
@example(text="100:inf:50")
def test_options_number_list(text):
    """``--loads`` / ``--fit-loads`` of tvms: GearTwinError (one line) or finite numbers."""
    from gear_twin.cli.options import number_list
    _check_list(lambda s: number_list("--loads", s), text)
