"""Errors carry their quantity as fields (key, value, unit, reason) and the front ends —
the command line, the gear_dynamics and optimizer nodes — name their own option or
parameter from those fields, never by parsing the message text; the (a, b) limits are one
check in the core; each node parameter is declared once (one table) and the declarations,
name sets and requests derive from it.

The expected messages below are written out by hand (the one-line contract
``<key> = <value>: <reason>`` that the CLI prints after ``gear-twin: error:``); the
limits they quote are recomputed here with the core's own limit functions
(:func:`~gear_twin.core.flank.physical.max_b`, :func:`~gear_twin.core.flank.deviation.
a_limit`), which are tested against the generated flank elsewhere (test_surfaces.py).
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import pickle
from pathlib import Path

import pytest

from gear_twin.cli.main import main
from gear_twin.cli.options import QUANTITY_OPTIONS, as_option_error, resolve_modification
from gear_twin.config.loader import config_with, load_config
from gear_twin.core.admissible import check_scheme
from gear_twin.core.flank.deviation import a_limit
from gear_twin.core.flank.limits import check_coefficients
from gear_twin.core.flank.physical import max_b
from gear_twin.core.pair import GearPair
from gear_twin.errors import ConfigError, GearTwinError

PACKAGE = Path(__file__).resolve().parents[1] / "gear_twin"
#: the package's error classes: an ``except`` of one of them must read the fields
OURS = {"GearTwinError", "ConfigError", "DataError"}


@pytest.fixture(scope="module")
def pair():
    return GearPair(load_config())


# ------------------------------------------------------------------ the error itself
def test_an_error_keeps_its_fields_and_its_one_line():
    """The message is made from the fields, exactly as the messages were written before
    (``key = value: reason``, ``key: reason``, ``key contains v: reason``, a plain line)."""
    e = ConfigError("must be >= 0", key="dynamics.mesh_damping_ratio", value=-1.5)
    assert (e.key, e.value, e.reason, e.unit) == \
        ("dynamics.mesh_damping_ratio", -1.5, "must be >= 0", None)
    assert str(e) == "dynamics.mesh_damping_ratio = -1.5: must be >= 0"
    assert str(GearTwinError("needs at least one value", key="speeds_rpm")) == \
        "speeds_rpm: needs at least one value"
    assert str(GearTwinError("every value must be in [0.1, 2000] N m", key="loads",
                             value=0.0, sep=" contains ")) == \
        "loads contains 0.0: every value must be in [0.1, 2000] N m"
    plain = GearTwinError("standard output   is\nclosed")
    assert (str(plain), plain.key, plain.reason) == \
        ("standard output is closed", None, "standard output is closed")
    # renamed: same class, value, reason; a new key (and separator / kind)
    r = e.renamed("mesh_damping_ratio", kind="parameter")
    assert type(r) is ConfigError and (r.key, r.value, r.reason) == \
        ("mesh_damping_ratio", -1.5, "must be >= 0")
    assert str(r) == "parameter mesh_damping_ratio = -1.5: must be >= 0"
    assert str(e.renamed("--damping", sep=" ")) == "--damping -1.5: must be >= 0"


def test_fields_survive_pickling():
    """A worker process (pool, Dask) hands its errors back pickled: the fields too."""
    e = GearTwinError("must be >= 2", key="population", value=1, unit="1")
    back = pickle.loads(pickle.dumps(e))
    assert type(back) is GearTwinError
    assert (back.key, back.value, back.unit, back.reason, str(back)) == \
        ("population", 1, "1", "must be >= 2", "population = 1: must be >= 2")
    plain = pickle.loads(pickle.dumps(ConfigError("needs a value", key="x")))
    assert type(plain) is ConfigError and str(plain) == "x: needs a value"
    # a subclass with its own constructor keeps its attributes too
    import errno
    from gear_twin.io.bag.writer import BagWriteError
    w = BagWriteError(Path("/tmp/b"), OSError(errno.ENOSPC, "No space left"), 3)
    back = pickle.loads(pickle.dumps(w))
    assert (type(back), back.recoverable, back.path, str(back)) == \
        (BagWriteError, 3, Path("/tmp/b"), str(w))


# ------------------------------------------------------------------ a config key
def test_config_key_error_fields():
    """A bad config value raises ConfigError whose key is the dotted config key and whose
    value is the value given (not text to be parsed back)."""
    with pytest.raises(ConfigError) as info:
        config_with(load_config(), {"dynamics": {"mesh_damping_ratio": -0.5}})
    e = info.value
    assert e.key == "dynamics.mesh_damping_ratio" and e.value == -0.5
    assert str(e) == f"dynamics.mesh_damping_ratio = -0.5: {e.reason}"
    assert e.reason.startswith("must be")


# ------------------------------------------------------------------ a CLI option
def test_cli_option_error_fields(pair):
    """The core's GA error keyed ``population`` becomes the option ``--pop`` with the same
    value and reason; ``--b`` beyond the geometry's limit is refused by the one (a, b)
    check, renamed to the option, with the limit of max_b in the reason."""
    from gear_twin.core.optimize.ga import optimize
    from gear_twin.core.optimize.objective import EvaluationContext, SyntheticProvider
    ctx = EvaluationContext.from_config(pair.cfg, provider=SyntheticProvider(), pair=pair)
    with pytest.raises(GearTwinError) as info:
        optimize(ctx, population=1, generations=1, progress=False)
    core = info.value
    assert (core.key, core.value, core.reason) == ("population", 1, "must be >= 2")
    opt = as_option_error(core, QUANTITY_OPTIONS)
    assert (opt.key, opt.value, opt.reason, str(opt)) == \
        ("--pop", 1, "must be >= 2", "--pop 1: must be >= 2")

    args = argparse.Namespace(a=None, b=10.0, tip_relief_um=None, crown_um=None,
                              scheme=None)
    with pytest.raises(GearTwinError) as info:
        resolve_modification(args, pair)
    e = info.value
    bmax = max_b(pair.geo, pair.cfg.modification)
    assert (e.key, e.value, e.unit) == ("--b", 10.0, "1/cm")
    assert str(e) == (f"--b = 10: this geometry admits b <= {bmax:.4g} (1/cm; beyond, "
                      f"Eq. 31 has no real root on this face or the crown exceeds 2 mm)")


def test_cli_physical_amount_names_its_option(pair):
    """A crown beyond reach is refused naming ``--crown-um`` with the value given in um
    (the core's error is keyed ``crown``); a tip relief beyond reach ``--tip-relief-um``."""
    for option, attr in (("--crown-um", "crown_um"), ("--tip-relief-um", "tip_relief_um")):
        args = argparse.Namespace(a=None, b=None, tip_relief_um=None, crown_um=None,
                                  scheme=None)
        setattr(args, attr, 1e5)
        with pytest.raises(GearTwinError) as info:
            resolve_modification(args, pair)
        e = info.value
        assert (e.key, e.value, e.unit) == (option, 1e5, "um")
        assert str(e).startswith(f"{option} = 100000: more than the ")


def test_cli_prints_the_renamed_error(capsys):
    """End to end: one line ``gear-twin: error: --b = 10: …``, exit status 2."""
    assert main(["tca", "--b", "10"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gear-twin: error: --b = 10: this geometry "
                                               "admits b <= ")


# ------------------------------------------------------------------ (a, b) checked once
def test_one_ab_check_for_the_cli_the_config_and_the_node(pair):
    """The CLI's --a / --b, a config scheme and the node's modification_a / _b are refused
    by the same check: the same reason, each front end naming its own key."""
    cfg, geo = pair.cfg, pair.geo
    amax, bmax = a_limit(geo), max_b(geo, cfg.modification)
    assert 0 < amax < 0.1 and bmax > 0
    for a, b, key in ((min(1.5 * amax, 0.1), 0.0, "a"), (0.0, 2 * bmax, "b")):
        with pytest.raises(GearTwinError) as info:
            check_coefficients(geo, cfg.modification, a, b)
        core = info.value
        assert core.key == key and core.value == (a if key == "a" else b)
        limit = f"{amax:.4g}" if key == "a" else f"{bmax:.4g}"
        assert limit in core.reason
        args = argparse.Namespace(a=a, b=b, tip_relief_um=None, crown_um=None, scheme=None)
        with pytest.raises(GearTwinError) as cli:
            resolve_modification(args, pair)
        assert cli.value.key == f"--{key}" and cli.value.reason == core.reason
        scheme_cfg = config_with(cfg, {"schemes": [{"name": "s", "label": "S", "a": a,
                                                    "b": b}],
                                       "lte_experiment": {"scheme": "s"}})
        with pytest.raises(ConfigError) as conf:
            check_scheme(scheme_cfg, geo, "s")
        assert conf.value.key == f"schemes[0].{key}" and conf.value.reason == core.reason
        assert str(conf.value).startswith(f"schemes[0].{key} = {core.value:g} (scheme s): ")
    check_coefficients(geo, cfg.modification, 0.999 * amax, 0.999 * bmax)   # admitted


# ------------------------------------------------------------------ node parameters
def test_node_parameter_error_fields():
    """gear_dynamics names its parameter for a core key: the config key of the model
    rebuild (dynamics.mesh_damping_ratio) and the (a, b) check's ``b``."""
    pytest.importorskip("rclpy")
    from gear_twin.nodes.dynamics_params import PARAMETER_OF_FIELD, PARAMETER_OF_QUANTITY
    from gear_twin.nodes.optimizer import parameter_message
    from gear_twin.nodes.params import parameter_error
    with pytest.raises(ConfigError) as info:
        config_with(load_config(), {"dynamics": {"mesh_damping_ratio": -0.5}})
    e = parameter_error(info.value, PARAMETER_OF_QUANTITY)
    assert (e.key, e.value, e.kind) == ("mesh_damping_ratio", -0.5, "parameter")
    assert str(e) == f"parameter mesh_damping_ratio = -0.5: {info.value.reason}"
    cfg = load_config()
    pair = GearPair(cfg)
    with pytest.raises(GearTwinError) as info:
        check_coefficients(pair.geo, cfg.modification, 0.0, 0.9)
    e = parameter_error(info.value, PARAMETER_OF_FIELD)
    assert (e.key, e.value) == ("modification_b", 0.9)
    assert str(e).startswith("parameter modification_b = 0.9: this geometry admits b <= ")
    # the optimizer: the plan's ``loads`` is its parameter loads_Nm
    from gear_twin.core.rig.experiment import check_settings
    with pytest.raises(GearTwinError) as info:
        check_settings(cfg, {"loads_Nm": [100.0, -5.0]})
    assert parameter_message(info.value) == \
        "loads_Nm contains -5.0: every value must be in [0.1, 2000] N m"
    unknown = GearTwinError("bad", key="not_a_parameter", value=1)
    assert parameter_error(unknown, PARAMETER_OF_QUANTITY) is unknown


class _RecordingNode:
    """Stands in for rclpy's Node in :func:`gear_twin.nodes.params.declare`: records each
    declaration (name, default, descriptor)."""

    def __init__(self) -> None:
        self.declared: dict = {}

    def declare_parameter(self, name, value, descriptor):
        assert name not in self.declared, f"{name} declared twice"
        self.declared[name] = (value, descriptor)
        return type("P", (), {"value": value})()

    def add_on_set_parameters_callback(self, callback):
        self.array_check = callback


@pytest.mark.parametrize("node", ["gear_dynamics", "optimizer"])
def test_each_node_parameter_is_declared_once_from_its_table(node):
    """Every row of the table is declared once with its default and range; the request
    groups are exactly the fields of the core's settings objects."""
    pytest.importorskip("rclpy")
    from gear_twin.nodes import dynamics_params, optimizer_params
    from gear_twin.nodes.params import declare, names_of, request
    cfg = load_config()
    table = (dynamics_params if node == "gear_dynamics" else optimizer_params).PARAMETERS
    names = [p.name for p in table]
    assert len(names) == len(set(names))
    rec = _RecordingNode()
    if node == "gear_dynamics":
        declare(rec, table, cfg)
    else:
        from gear_twin.core.rig.experiment import ExperimentPlan
        declare(rec, table, ExperimentPlan.from_config(cfg))
    assert list(rec.declared) == names
    for p in table:
        value, d = rec.declared[p.name]
        assert d.read_only == p.read_only and d.description.startswith(p.help)
        if p.kind == "double":
            r = d.floating_point_range[0]
            assert (r.from_value, r.to_value) == (p.lo, p.hi) and p.lo <= value <= p.hi
        elif p.kind == "integer":
            r = d.integer_range[0]
            assert (r.from_value, r.to_value) == (p.lo, p.hi) and p.lo <= value <= p.hi
        if p.choices:
            assert value in p.choices
    values = {n: v for n, (v, _) in rec.declared.items()}
    if node == "gear_dynamics":
        from gear_twin.core.rig.grating import GratingSpec
        from gear_twin.core.rig.plant import DynamicsPlant, ModelSettings
        settings = ModelSettings(**request(table, "model", values.get))
        assert settings.mesh_damping_ratio == cfg.dynamics.mesh_damping_ratio
        assert settings.config == cfg and settings.substeps is None   # '': the default
        assert set(request(table, "grating", values.get)) <= \
            {f.name for f in dataclasses.fields(GratingSpec)}
        mod = request(table, "modification", values.get)
        assert mod == {"scheme": cfg.lte_experiment.scheme, "a": 0.0, "b": 0.0,
                       "lead_slope": 0.0}
        DynamicsPlant(cfg).set_modification(**mod)        # the plant's own signature
        assert names_of(table, "plant") == {"transient", "tvms_torque_step_Nm"}
    else:
        from gear_twin.core.rig.conductor import ConductSettings
        from gear_twin.core.rig.experiment import ExperimentPlan, GaSettings
        assert ConductSettings(**request(table, "conduct", values.get)) == ConductSettings()
        ga = GaSettings(**request(table, "ga", values.get))
        assert (ga.population, ga.workers, ga.scheduler) == \
            (cfg.optimizer.population, None, None)
        plan = ExperimentPlan.from_config(cfg, **request(table, "plan", values.get))
        assert plan == ExperimentPlan.from_config(cfg)


# ------------------------------------------------------------------ no text parsing
def _text_parsing(source: str) -> list[str]:
    """Where ``source`` recovers a quantity from an error's message text: the old parser
    (``split_quantity``) or a string method / regex applied to ``str(exc)`` (or a name
    bound to it) inside ``except GearTwinError as exc`` (or ConfigError / DataError)."""
    tree = ast.parse(source)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.Name, ast.Attribute)):
            name = getattr(node, "name", None) or getattr(node, "id", None) or \
                getattr(node, "attr", None)
            if name == "split_quantity":
                found.append(f"line {node.lineno}: split_quantity")
        if not (isinstance(node, ast.ExceptHandler) and node.name and node.type is not None
                and OURS & {getattr(t, "id", getattr(t, "attr", ""))
                            for t in ast.walk(node.type)}):
            continue
        exc = node.name
        texts = {exc}

        def is_text(e) -> bool:
            if isinstance(e, ast.Call) and getattr(e.func, "id", "") == "str" and e.args:
                return isinstance(e.args[0], ast.Name) and e.args[0].id == exc
            return isinstance(e, ast.Name) and e.id in texts - {exc}
        for sub in ast.walk(node):
            if isinstance(sub, ast.Assign) and is_text(sub.value):
                texts |= {t.id for t in sub.targets if isinstance(t, ast.Name)}
        joined = {id(a) for sub in ast.walk(node) if isinstance(sub, ast.Call)
                  and getattr(sub.func, "attr", "") == "join" for a in sub.args}
        for sub in ast.walk(node):
            if not isinstance(sub, ast.Call) or id(sub) in joined:   # " ".join(…split())
                continue                                            # only folds spaces
            f = sub.func
            if isinstance(f, ast.Attribute) and f.attr in (
                    "split", "rsplit", "partition", "startswith", "endswith", "index",
                    "find") and is_text(f.value):
                found.append(f"line {sub.lineno}: {ast.unparse(sub)[:60]}")
            if isinstance(f, ast.Attribute) and f.attr in ("match", "search", "fullmatch") \
                    and any(is_text(a) for a in sub.args):
                found.append(f"line {sub.lineno}: {ast.unparse(sub)[:60]}")
    return found


def test_the_text_parsing_check_can_fail():
    """The check below sees each way the message text was parsed before."""
    planted = '''
def split_quantity(message): ...
try:
    pass
except GearTwinError as exc:
    text = str(exc)
    option = "--crown-um" if text.startswith("crown") else "--tip-relief-um"
    detail = str(exc).split(": ", 1)[-1]
    m = _QUANTITY.match(str(exc))
'''
    found = _text_parsing(planted)
    assert len(found) == 4, found


def test_no_front_end_parses_error_text():
    """Nowhere in the package is an error's quantity recovered from its message."""
    bad = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        hits = _text_parsing(path.read_text())
        if hits:
            bad[str(path.relative_to(PACKAGE))] = hits
    assert not bad, bad


@pytest.mark.ros
def test_optimizer_node_refuses_from_its_table():
    """The optimizer node (real rclpy, loopback namespace) refuses a value outside a
    parameter's choices and names its own parameter for a core key (``loads``)."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from gear_twin.nodes.optimizer import Optimizer
    from gear_twin.runtime.rosenv import ensure_localhost_discovery
    assert ensure_localhost_discovery() == "LOCALHOST"
    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = Optimizer(context=ctx)
        try:
            res = node._validate([Parameter("ga_backend", value="fast")])
            assert not res.successful
            assert res.reason == "parameter ga_backend = 'fast': must be one of serial, " \
                                 "pool, dask"
            res = node._validate([Parameter("loads_Nm", value=[100.0, -5.0])])
            assert res.reason == "parameter loads_Nm contains -5.0: every value must be in " \
                                 "[0.1, 2000] N m"
            assert node._validate([Parameter("ga_backend", value="pool")]).successful
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
