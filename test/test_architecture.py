"""The layout's properties, checked on the source (docs/ARCHITECTURE.md states them).

Every check reads the package with :mod:`ast` (nothing is imported), so a failure names
the file and line to change:

1. no import cycle between the package's modules, function-local imports included;
2. function-local imports only for the optional or heavy dependencies in ``LAZY_OK``
   (and, outside ``nodes/``, the ROS client libraries and ``gear_twin.nodes``, which load
   rclpy), or inside ``try: ... except ImportError``; in ``cli/`` any (a command imports
   the core it runs inside ``run``, so that ``gear-twin --help`` loads no scipy);
3. layering: the science core (``core/``, ``config/``, ``units``, ``errors``) imports no
   ROS package and nothing but ``runtime/`` (resources, thread limits) of the outer
   layers ``io/``, ``analysis/``, ``report/``, ``nodes/``, ``cli/``;
   ``io/``, ``analysis/``, ``report/`` never import ``nodes/`` or ``cli/``;
4. unit conversions are written once (``gear_twin/units.py``): no other module multiplies
   or divides by 1e6 / 1e-6 or by π/30-style rpm factors, or defines an arcsecond;
5. one definition each: a public class is defined in one module only (one ``GearPair``,
   one ``PhysicalModification``, one ``Scheme`` ...), the retired duplicates
   (``RETIRED``) stay gone, and the unit names (``UNIT_NAMES``) live in units.py;
6. no module longer than ``MAX_LINES`` (the guide is ~400 lines; a few modules that are
   one job with long equations stay below the hard limit), every module has a docstring;
7. at package level: every arrow points down the layers of the picture (``LAYERS``:
   units, errors < limits, runtime < config < core < io < analysis < report, nodes <
   pipeline < cli, benchmarks, examples); the config is a schema leaf (``config/`` imports nothing of
   ``core/``); the core reads no YAML (no ``load_config`` / ``config_with`` / YAML reader
   outside doctests: it is handed Config objects); no import cycle between packages (the
   top areas, and the sub-packages and top modules inside each area: ``core.contact``,
   ``core.pair`` ...); every ``load_config`` of a command, node or pipeline is admitted
   by the core (``checked(load_config(...))``) before a model is built, except the
   nodes in ``TEETH_ONLY`` that read no more than the tooth numbers.

Each check is a function of a module map; ``test_the_checks_can_fail`` runs all of them
on a small generated package, clean and with one planted violation of each kind.
"""
from __future__ import annotations

import ast
import math
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "gear_twin"
ROS_PACKAGES = {"rclpy", "rosidl_runtime_py", "builtin_interfaces", "rcl_interfaces",
                "std_msgs", "sensor_msgs", "geometry_msgs", "diagnostic_msgs",
                "rosgraph_msgs", "std_srvs", "launch", "launch_ros", "ament_index_python"}
#: optional or heavy dependencies that may be imported inside a function anywhere
LAZY_OK = {"matplotlib", "dask", "distributed", "pymoo", "launch", "launch_ros",
           "ament_index_python", "gmsh", "skfem"}
CORE = ("core", "config", "units", "errors", "limits")
MAX_LINES = 450


def _modules(pkg: Path = PKG) -> dict[str, Path]:
    """Dotted module name -> file of every module of the package at ``pkg``."""
    out = {}
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(importer: str, node: ast.AST, modules: dict[str, Path] = MODULES) -> list[str]:
    """Package modules an import statement loads (submodules where named)."""
    names = []
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            pkg = importer.split(".")
            if modules[importer].name != "__init__.py":
                pkg = pkg[:-1]
            pkg = pkg[:len(pkg) - (node.level - 1)]
            base = ".".join(pkg + ([base] if base else []))
        for a in node.names:
            sub = f"{base}.{a.name}"
            names.append(sub if sub in modules else base)
    return [n for n in names if n in modules]


def _imports(path: Path):
    """(node, is_function_local, protected_by_try_importerror) for every import."""
    tree = ast.parse(path.read_text(), str(path))
    out = []

    def catches_import_error(tr: ast.Try) -> bool:
        for h in tr.handlers:
            if h.type is None:
                return True
            if {n.id for n in ast.walk(h.type) if isinstance(n, ast.Name)} & \
                    {"ImportError", "ModuleNotFoundError"}:
                return True
        return False

    def visit(node, local, protected):
        for child in ast.iter_child_nodes(node):
            prot = protected or (isinstance(node, ast.Try) and child in node.body
                                 and catches_import_error(node))
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                out.append((child, local, prot))
            visit(child, local or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                     ast.Lambda)), prot)

    visit(tree, False, False)
    return out


def _top(node) -> str:
    if isinstance(node, ast.Import):
        return node.names[0].name.split(".")[0]
    return "gear_twin" if node.level else (node.module or "").split(".")[0]


def _graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    graph = {}
    for mod, path in modules.items():
        graph[mod] = {t for node, _l, _p in _imports(path) for t in _resolve(mod, node, modules)
                      if t != mod and not mod.startswith(t + ".")}
        # importing gear_twin.a.b runs gear_twin/a/__init__.py: edges to parent packages are
        # implied and not cycles unless an __init__ imports back (checked: they are empty)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def _area(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else ""


# --------------------------------------------------------------------------- the checks
# Each returns its violations for a module map, so that test_the_checks_can_fail can run
# the very same code on a small package with one violation of each kind.

def import_cycles(modules: dict[str, Path]) -> list[list[str]]:
    return _cycles(_graph(modules))


def non_empty_package_inits(modules: dict[str, Path]) -> list[str]:
    bad = []
    for mod, path in modules.items():
        if path.name == "__init__.py" and "." in mod:
            bad += [f"{mod}: line {n.lineno}" for n, _l, _p in _imports(path)
                    if _resolve(mod, n, modules)]
    return bad


def bad_function_local_imports(modules: dict[str, Path]) -> list[str]:
    bad = []
    for mod, path in modules.items():
        in_nodes = _area(mod) == "nodes"
        for node, local, protected in _imports(path):
            if not local or protected:
                continue
            top = _top(node)
            if top in LAZY_OK or (top in ROS_PACKAGES and not in_nodes):
                continue
            if not in_nodes and any(_area(m) == "nodes" for m in _resolve(mod, node, modules)):
                continue   # the ROS graph (rclpy) loaded only by the command that runs it
            if _area(mod) == "cli":
                continue   # the front door: a command imports what it runs when it runs
            bad.append(f"{mod}:{node.lineno} {ast.unparse(node)}")
    return bad


def core_layer_violations(modules: dict[str, Path]) -> list[str]:
    bad = []
    for mod, path in modules.items():
        if _area(mod) not in CORE:
            continue
        for node, _l, _p in _imports(path):
            if _top(node) in ROS_PACKAGES:
                bad.append(f"{mod}:{node.lineno} imports {ast.unparse(node)}")
            for t in _resolve(mod, node, modules):
                if _area(t) not in CORE + ("runtime",) and "." in t:
                    bad.append(f"{mod}:{node.lineno} imports {t}")
    return bad


def data_layer_violations(modules: dict[str, Path], area: str) -> list[str]:
    bad = []
    for mod, path in modules.items():
        if _area(mod) != area:
            continue
        for node, _l, _p in _imports(path):
            if _top(node) in ROS_PACKAGES - LAZY_OK:
                bad.append(f"{mod}:{node.lineno} imports {ast.unparse(node)}")
            bad += [f"{mod}:{node.lineno} imports {t}" for t in _resolve(mod, node, modules)
                    if _area(t) in ("nodes", "cli", "pipeline")]
    return bad


def _is_const(node, values) -> bool:
    return isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and \
        not isinstance(node.value, bool) and any(
            math.isclose(node.value, v, rel_tol=1e-12) for v in values)


def _is_pi(node) -> bool:
    return (isinstance(node, ast.Attribute) and node.attr == "pi") or \
        (isinstance(node, ast.Name) and node.id == "pi")


def _is_product(node) -> bool:
    return isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div))


def _factors(node) -> list:
    """The operands of a chain of * and / (``w * math.pi / 30`` -> w, math.pi, 30)."""
    if _is_product(node):
        return _factors(node.left) + _factors(node.right)
    return [node]


#: names that only gear_twin/units.py may define (exact spelling: a local ``mm = ...``
#: is fine), and names that may not be defined in any spelling
UNIT_NAMES = {"MM", "CM", "UM", "DEG", "ARCMIN", "REV", "RPM", "MPA", "GPA", "_MM", "_DEG"}
ARCSEC_NAMES = {"ARCSEC", "ARCSEC_PER_RAD", "RAD_PER_ARCSEC", "_ARCSEC", "_UM"}


def unit_conversions_outside_units(modules: dict[str, Path]) -> list[str]:
    bad = []
    for mod, path in modules.items():
        if mod.endswith(".units") and mod.count(".") == 1:
            continue
        tree = ast.parse(path.read_text())
        inner = {id(s) for n in ast.walk(tree) if _is_product(n)
                 for s in (n.left, n.right) if _is_product(s)}
        for node in ast.walk(tree):
            if _is_product(node) and id(node) not in inner:   # a whole chain a * b / c
                factors = _factors(node)
                if any(_is_const(s, (1e6, 1e-6)) for s in factors):
                    bad.append(f"{mod}:{node.lineno} µm factor: {ast.unparse(node)}")
                elif any(_is_pi(s) for s in factors) and \
                        any(_is_const(s, (30.0, 60.0, 3600.0)) for s in factors):
                    bad.append(f"{mod}:{node.lineno} rpm/arcsec factor: {ast.unparse(node)}")
            if isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    if isinstance(t, ast.Name) and (t.id in UNIT_NAMES
                                                    or t.id.upper() in ARCSEC_NAMES):
                        bad.append(f"{mod}:{node.lineno} defines {t.id}")
    return bad


#: one definition each (property 3): names retired for the one kept (GearPair,
#: PhysicalModification, the unit functions) must not come back
RETIRED = {"PhysicalCandidate", "compliance_for", "gaps_for", "tvms_for_modification"}


def duplicate_definitions(modules: dict[str, Path]) -> list[str]:
    """Public classes defined in more than one module, and retired names defined at all."""
    where: dict[str, list[str]] = {}
    bad = []
    for mod, path in modules.items():
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, (ast.ClassDef, ast.FunctionDef)) and node.name in RETIRED:
                bad.append(f"{mod}:{node.lineno} defines retired {node.name}")
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                where.setdefault(node.name, []).append(mod)
    bad += [f"class {name} defined in {', '.join(mods)}"
            for name, mods in sorted(where.items()) if len(mods) > 1]
    return bad


def config_imports_of_core(modules: dict[str, Path]) -> list[str]:
    """Imports of ``core/`` in ``config/`` (the schema leaf)."""
    return [f"{mod}:{node.lineno} imports {t}" for mod, path in modules.items()
            if _area(mod) == "config" for node, _l, _p in _imports(path)
            for t in _resolve(mod, node, modules) if _area(t) == "core"]


#: what reads a config file: the loader's entry points and the YAML readers
YAML_READERS = {"load_config", "config_with", "read_config_yaml", "deep_merge"}


def core_yaml_reads(modules: dict[str, Path]) -> list[str]:
    """Places in ``core/`` (code, not doctests) that import or call a config reader."""
    bad = []
    for mod, path in modules.items():
        if _area(mod) != "core":
            continue
        for node, _l, _p in _imports(path):
            if _top(node) in ("yaml", "ruamel") or any(
                    t.endswith((".loader", ".yaml_safe")) for t in _resolve(mod, node, modules)):
                bad.append(f"{mod}:{node.lineno} {ast.unparse(node)}")
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                    node.func.id in YAML_READERS:
                bad.append(f"{mod}:{node.lineno} calls {node.func.id}")
    return bad


def package_cycles(modules: dict[str, Path]) -> list[list[str]]:
    """Cycles between the packages at depth 2 (``x.core``, ``x.config`` ...) and 3
    (``x.core.contact``, ``x.core.pair`` ...; a module directly in an area is its own)."""
    graph = _graph(modules)
    out = []
    for depth in (2, 3):
        pg: dict[str, set[str]] = {}
        for mod, targets in graph.items():
            a = ".".join(mod.split(".")[:depth])
            pg.setdefault(a, set()).update(
                b for t in targets if (b := ".".join(t.split(".")[:depth])) != a)
        out += _cycles(pg)
    return out


#: the layers of docs/ARCHITECTURE.md, bottom up: an area imports only lower ranks (or itself)
LAYERS = {"units": 0, "errors": 0, "limits": 1, "runtime": 1, "config": 2, "core": 3,
          "io": 4, "analysis": 5, "report": 6, "nodes": 6, "pipeline": 7, "cli": 8,
          "benchmarks": 8, "examples": 8}


def upward_imports(modules: dict[str, Path]) -> list[str]:
    """Imports from an area to one of the same or a higher layer (``LAYERS``), and areas
    without a layer (a new package gets its place in the picture first)."""
    bad = []
    for mod, path in modules.items():
        src = _area(mod)
        if not src:
            continue          # the package's own __init__ (the discovery default)
        if src not in LAYERS:
            bad.append(f"{mod}: area {src!r} has no layer")
            continue
        for node, _l, _p in _imports(path):
            for t in _resolve(mod, node, modules):
                dst = _area(t)
                if dst and dst != src and LAYERS.get(dst, 99) >= LAYERS[src]:
                    bad.append(f"{mod}:{node.lineno} ({src}) imports {t} ({dst}): upwards")
    return bad


#: nodes that take nothing but the tooth numbers from their config (no model is built)
TEETH_ONLY = {"nodes.motor_torque", "nodes.lte_estimator"}


def unchecked_entry_configs(modules: dict[str, Path]) -> list[str]:
    """``load_config(...)`` calls of ``cli/``, ``nodes/``, ``pipeline/`` not wrapped in
    ``checked(...)`` (the core's admissibility check, :mod:`gear_twin.core.admissible`)."""
    bad = []
    for mod, path in modules.items():
        if _area(mod) not in ("cli", "nodes", "pipeline") or \
                mod.split(".", 1)[-1] in TEETH_ONLY:
            continue
        tree = ast.parse(path.read_text())
        wrapped = {id(a) for n in ast.walk(tree) if isinstance(n, ast.Call)
                   and isinstance(n.func, ast.Name) and n.func.id == "checked"
                   for a in n.args}
        bad += [f"{mod}:{n.lineno} {ast.unparse(n)}" for n in ast.walk(tree)
                if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
                and n.func.id == "load_config" and id(n) not in wrapped]
    return bad


def long_modules(modules: dict[str, Path]) -> dict[str, int]:
    return {mod: n for mod, p in modules.items()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}


def modules_without_docstring(modules: dict[str, Path]) -> list[str]:
    return [mod for mod, p in modules.items() if p.name != "__init__.py"
            and not (ast.get_docstring(ast.parse(p.read_text())) or "").strip()]


# --------------------------------------------------------------------------- the tests
def test_no_import_cycles():
    cycles = import_cycles(MODULES)
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_package_inits_import_nothing_of_the_package():
    """Package __init__ files stay empty of package imports (the top-level one only
    imports the discovery default), so importing a submodule never loads a sibling."""
    bad = non_empty_package_inits(MODULES)
    assert not bad, bad


def test_function_local_imports_only_for_optional_or_heavy_dependencies():
    bad = bad_function_local_imports(MODULES)
    assert not bad, f"{len(bad)} function-local imports:\n" + "\n".join(bad)


def test_core_imports_no_ros_and_no_outer_layer():
    bad = core_layer_violations(MODULES)
    assert not bad, bad


@pytest.mark.parametrize("area", ["io", "analysis", "report"])
def test_data_layers_never_import_nodes_or_cli(area):
    bad = data_layer_violations(MODULES, area)
    assert not bad, bad


def test_unit_conversions_only_in_units_module():
    bad = unit_conversions_outside_units(MODULES)
    assert not bad, f"{len(bad)} unit conversions outside gear_twin/units.py:\n" + \
        "\n".join(bad)


def test_one_definition_each():
    bad = duplicate_definitions(MODULES)
    assert not bad, bad


def test_modules_stay_short():
    long = long_modules(MODULES)
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_every_module_has_a_docstring():
    bad = modules_without_docstring(MODULES)
    assert not bad, f"modules without a docstring: {bad}"


def test_config_is_a_schema_leaf():
    bad = config_imports_of_core(MODULES)
    assert not bad, "config/ imports the core:\n" + "\n".join(bad)


def test_core_reads_no_yaml():
    bad = core_yaml_reads(MODULES)
    assert not bad, "the core reads config files (pass a Config):\n" + "\n".join(bad)


def test_no_package_cycles():
    cycles = package_cycles(MODULES)
    assert not cycles, "package cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_every_arrow_points_down():
    bad = upward_imports(MODULES)
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def test_entry_points_admit_their_config():
    bad = unchecked_entry_configs(MODULES)
    assert not bad, "load_config without the core's check:\n" + "\n".join(bad)


# --------------------------------------------------------------------------- the checks fail
_CLEAN = {
    "__init__.py": "",
    "units.py": '"""Units."""\nimport math\nMM = 1e-3\nUM = 1e-6\nRPM = math.pi / 30.0\n',
    "core/__init__.py": "",
    "core/a.py": '"""A.\n\n>>> from demo.config.loader import load_config\n>>> load_config()\n"""\n'
                 'from demo.units import UM\n\n\ndef f(x):\n'
                 '    import matplotlib\n    try:\n        import numpy\n'
                 '    except ImportError:\n        numpy = None\n    return x / UM\n',
    "core/b.py": '"""B."""\nfrom demo.core import a\n\n\nclass Thing:\n    pass\n\n\n'
                 'def checked(cfg):\n    return cfg\n',
    "config/__init__.py": "",
    "config/loader.py": '"""L."""\nfrom demo.units import MM\n\n\ndef load_config(path=None):\n'
                        '    return MM\n',
    "cli/__init__.py": "",
    "cli/geometry.py": '"""G."""\nfrom demo.config.loader import load_config\n'
                       'from demo.core.b import checked\n\n\ndef run(args):\n'
                       '    return checked(load_config(args))\n',
    "io/__init__.py": "",
    "io/c.py": '"""C."""\nfrom demo.core.b import Thing\n',
    "nodes/__init__.py": "",
    "nodes/n.py": '"""N."""\nimport rclpy\nfrom demo.io import c\n',
}

#: one violation per check: (file, text) replacing or adding to the clean package
_BROKEN = {
    "cycle (function-local import)": (import_cycles, "core/a.py",
                                      _CLEAN["core/a.py"] + "\n\ndef g():\n"
                                      "    from demo.core import b\n    return b\n"),
    "package __init__ importing a sibling": (non_empty_package_inits, "core/__init__.py",
                                             "from demo.core import b\n"),
    "function-local import of a light dependency": (bad_function_local_imports, "core/b.py",
                                                    '"""B."""\n\n\ndef g():\n'
                                                    '    import json\n    return json\n'),
    "core importing rclpy": (core_layer_violations, "core/b.py", '"""B."""\nimport rclpy\n'),
    "core importing io": (core_layer_violations, "core/b.py",
                          '"""B."""\nfrom demo.io import c\n'),
    "io importing nodes": (lambda m: data_layer_violations(m, "io"), "io/c.py",
                           '"""C."""\nfrom demo.nodes import n\n'),
    "µm factor": (unit_conversions_outside_units, "core/b.py", '"""B."""\nx = 2.0 * 1e6\n'),
    "rpm factor": (unit_conversions_outside_units, "core/b.py",
                   '"""B."""\nimport math\nw = 3000 * math.pi / 30.0\n'),
    "arcsecond defined": (unit_conversions_outside_units, "core/b.py",
                          '"""B."""\nARCSEC_PER_RAD = 206264.8\n'),
    "class defined twice": (duplicate_definitions, "io/c.py",
                            '"""C."""\n\n\nclass Thing:\n    pass\n'),
    "retired name back": (duplicate_definitions, "io/c.py",
                          '"""C."""\n\n\ndef compliance_for(cfg, geo):\n    pass\n'),
    "long module": (long_modules, "core/b.py", '"""B."""\n' + "x = 1\n" * MAX_LINES),
    "no docstring": (modules_without_docstring, "core/b.py", "x = 1\n"),
    "config importing core": (config_imports_of_core, "config/loader.py",
                              '"""L."""\nfrom demo.core import b\n'),
    "core calling load_config": (core_yaml_reads, "core/b.py",
                                 '"""B."""\nfrom demo.config import loader\n\n\n'
                                 'def g():\n    return loader.load_config()\n'),
    "core calling load_config by name": (core_yaml_reads, "core/b.py",
                                         '"""B."""\n\n\ndef g(load_config):\n'
                                         '    return load_config()\n'),
    "core importing yaml": (core_yaml_reads, "core/b.py", '"""B."""\nimport yaml\n'),
    "package cycle (no module cycle)": (package_cycles, "core/a.py",
                                        _CLEAN["core/a.py"] + "from demo import io\n"),
    "arrow up (core importing nodes)": (upward_imports, "core/b.py",
                                        '"""B."""\nfrom demo.nodes import n\n'),
    "area without a layer": (upward_imports, "plugins/p.py", '"""P."""\n'),
    "load_config unchecked at an entry point": (unchecked_entry_configs, "cli/geometry.py",
                                                '"""G."""\nfrom demo.config.loader import '
                                                'load_config\n\n\ndef run(args):\n'
                                                '    return load_config(args)\n'),
}


def _package(root: Path, files: dict[str, str]) -> dict[str, Path]:
    for rel, text in files.items():
        path = root / "demo" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return _modules(root / "demo")


def test_the_checks_can_fail(tmp_path):
    """Every check passes on a small clean package (lazy matplotlib, numpy under
    try/except ImportError, rclpy only in nodes/, conversions only in units.py) and reports
    the one violation planted in a copy of it; the cycle finder sees a 2-cycle and no
    cycle in a chain."""
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    clean = _package(tmp_path / "clean", _CLEAN)
    for name, (check, _rel, _text) in _BROKEN.items():
        assert not check(clean), f"{name}: the clean package fails the check"
    for i, (name, (check, rel, text)) in enumerate(_BROKEN.items()):
        broken = _package(tmp_path / f"broken{i}", {**_CLEAN, rel: text})
        assert check(broken), f"{name}: not detected"
