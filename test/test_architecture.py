"""The layout's properties, checked on the source (docs/ARCHITECTURE.md states them).

Every check reads the package with :mod:`ast` (nothing is imported), so a failure names
the file and line to change:

1. no import cycle between the package's modules, function-local imports included;
2. function-local imports only for the optional or heavy dependencies in ``LAZY_OK``
   (and, outside ``nodes/``, the ROS client libraries and ``gear_twin.nodes``, which load
   rclpy), or inside ``try: ... except ImportError``;
3. layering: the science core (``core/``, ``config/``, ``units``, ``errors``) imports no
   ROS package and nothing but ``runtime/`` (resources, thread limits) of the outer
   layers ``io/``, ``analysis/``, ``report/``, ``nodes/``, ``cli/``;
   ``io/``, ``analysis/``, ``report/`` never import ``nodes/`` or ``cli/``;
4. unit conversions are written once (``gear_twin/units.py``): no other module multiplies
   or divides by 1e6 / 1e-6 or by π/30-style rpm factors, or defines an arcsecond;
5. no module longer than ``MAX_LINES`` (the guide is ~400 lines; a few modules that are
   one job with long equations stay below the hard limit).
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
           "ament_index_python"}
CORE = ("core", "config", "units", "errors")
MAX_LINES = 450


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(importer: str, node: ast.AST) -> list[str]:
    """Package modules an import statement loads (submodules where named)."""
    names = []
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            pkg = importer.split(".")
            if MODULES[importer].name != "__init__.py":
                pkg = pkg[:-1]
            pkg = pkg[:len(pkg) - (node.level - 1)]
            base = ".".join(pkg + ([base] if base else []))
        for a in node.names:
            sub = f"{base}.{a.name}"
            names.append(sub if sub in MODULES else base)
    return [n for n in names if n in MODULES]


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


def _graph() -> dict[str, set[str]]:
    graph = {}
    for mod, path in MODULES.items():
        graph[mod] = {t for node, _l, _p in _imports(path) for t in _resolve(mod, node)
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


def test_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_package_inits_import_nothing_of_the_package():
    """Package __init__ files stay empty of package imports (the top-level one only
    imports the discovery default), so importing a submodule never loads a sibling."""
    bad = []
    for mod, path in MODULES.items():
        if path.name == "__init__.py" and mod != "gear_twin":
            bad += [f"{mod}: line {n.lineno}" for n, _l, _p in _imports(path)
                    if _resolve(mod, n)]
    assert not bad, bad


def test_function_local_imports_only_for_optional_or_heavy_dependencies():
    bad = []
    for mod, path in MODULES.items():
        in_nodes = _area(mod) == "nodes"
        for node, local, protected in _imports(path):
            if not local or protected:
                continue
            top = _top(node)
            if top in LAZY_OK or (top in ROS_PACKAGES and not in_nodes):
                continue
            if not in_nodes and any(_area(m) == "nodes" for m in _resolve(mod, node)):
                continue   # the ROS graph (rclpy) loaded only by the command that runs it
            bad.append(f"{path.relative_to(PKG.parent)}:{node.lineno} {ast.unparse(node)}")
    assert not bad, f"{len(bad)} function-local imports:\n" + "\n".join(bad)


def test_core_imports_no_ros_and_no_outer_layer():
    bad = []
    for mod, path in MODULES.items():
        if _area(mod) not in CORE:
            continue
        for node, _l, _p in _imports(path):
            if _top(node) in ROS_PACKAGES:
                bad.append(f"{mod}:{node.lineno} imports {ast.unparse(node)}")
            for t in _resolve(mod, node):
                if _area(t) not in CORE + ("runtime",) and t != "gear_twin":
                    bad.append(f"{mod}:{node.lineno} imports {t}")
    assert not bad, bad


@pytest.mark.parametrize("area", ["io", "analysis", "report"])
def test_data_layers_never_import_nodes_or_cli(area):
    bad = []
    for mod, path in MODULES.items():
        if _area(mod) != area:
            continue
        for node, _l, _p in _imports(path):
            if _top(node) in ROS_PACKAGES - LAZY_OK:
                bad.append(f"{mod}:{node.lineno} imports {ast.unparse(node)}")
            bad += [f"{mod}:{node.lineno} imports {t}" for t in _resolve(mod, node)
                    if _area(t) in ("nodes", "cli", "pipeline")]
    assert not bad, bad


def _is_const(node, values) -> bool:
    return isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and \
        not isinstance(node.value, bool) and any(
            math.isclose(node.value, v, rel_tol=1e-12) for v in values)


def _is_pi(node) -> bool:
    return (isinstance(node, ast.Attribute) and node.attr == "pi") or \
        (isinstance(node, ast.Name) and node.id == "pi")


def test_unit_conversions_only_in_units_module():
    bad = []
    for mod, path in MODULES.items():
        if mod == "gear_twin.units":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
                sides = (node.left, node.right)
                if any(_is_const(s, (1e6, 1e-6)) for s in sides):
                    bad.append(f"{mod}:{node.lineno} µm factor: {ast.unparse(node)}")
                elif any(_is_pi(s) for s in sides) and \
                        any(_is_const(s, (30.0, 60.0, 3600.0)) for s in sides):
                    bad.append(f"{mod}:{node.lineno} rpm/arcsec factor: {ast.unparse(node)}")
            if isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    if isinstance(t, ast.Name) and t.id.upper() in (
                            "ARCSEC", "ARCSEC_PER_RAD", "RAD_PER_ARCSEC", "_ARCSEC", "_UM"):
                        bad.append(f"{mod}:{node.lineno} defines {t.id}")
    assert not bad, f"{len(bad)} unit conversions outside gear_twin/units.py:\n" + \
        "\n".join(bad)


def test_modules_stay_short():
    long = {str(p.relative_to(PKG.parent)): n for p in MODULES.values()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_the_checks_can_fail(tmp_path):
    """The cycle finder and the unit check see what they are meant to see."""
    assert _cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []
    tree = ast.parse("x = y * 1e6\nz = w * math.pi / 30.0\n")
    ops = [n for n in ast.walk(tree) if isinstance(n, ast.BinOp)]
    assert any(_is_const(n.right, (1e6,)) for n in ops)
    assert any(_is_pi(n.left.right) for n in ops if isinstance(n.left, ast.BinOp))
