"""The packages' public faces: every ``gear_twin/**/__init__.py`` exports, lazily, what
callers outside the package use, and the outer layers import only those faces.

* every name of every ``__all__`` resolves (the face names a real object of the module it
  says), and ``dir()`` of a face is its ``__all__``;
* importing every face in a fresh process loads none of their modules (no numpy, no scipy:
  the lazy loading is real, not a re-export that imports everything);
* every face's names are documented: each appears, with a description, in the face's
  docstring, and each exported function or class has a docstring of its own;
* no exported attribute has the name of a module of its package (the import system would
  put the module in its place once the module is imported: the face would then answer two
  different objects for one name, depending on what was imported before);
* ``cli/``, ``report/``, ``benchmarks/`` (and ``analysis/``, ``nodes/``, ``pipeline/``,
  ``examples/``) import no inner module of ``core/``, ``config/`` or ``io/``: only packages (faces) and the names those export (an AST check,
  the same one run on a small planted package with one violation of each kind, so a check
  that stops seeing anything fails).

All are exact properties (names, module sets), no timings.
"""
from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import json
import subprocess
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "gear_twin"
#: the callers held to the faces, and the layers whose faces they must use
CALLERS = ("cli", "report", "benchmarks", "analysis", "pipeline", "examples", "nodes")
FACED = ("core", "config", "io")
#: faces that import nothing, not even lazy_loader (their names are their modules):
#: ``import gear_twin`` loads the top one and runtime (the discovery default), and an
#: example started outside the project's venv must get as far as its one-line hint
STDLIB_FACES = ("gear_twin", "gear_twin.runtime", "gear_twin.examples")


def _packages(pkg: Path = PKG) -> list[str]:
    return sorted(".".join(p.parent.relative_to(pkg.parent).parts)
                  for p in pkg.rglob("__init__.py"))


def _face_spec(init: Path) -> tuple[list[str], dict[str, list[str]]]:
    """(submodules, {submodule: [names]}) of a face's ``lazy_loader.attach`` call, or of a
    plain face (``__all__ = [its modules]``, see :data:`STDLIB_FACES`)."""
    tree = ast.parse(init.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "attach":
            kw = {k.arg: ast.literal_eval(k.value) for k in node.keywords}
            return list(kw.get("submodules") or []), dict(kw.get("submod_attrs") or {})
    for node in tree.body:
        if isinstance(node, ast.Assign) and [getattr(t, "id", "") for t in node.targets] \
                == ["__all__"]:
            return list(ast.literal_eval(node.value)), {}
    return [], {}


def _is_module(pkg_dir: Path, name: str) -> bool:
    return (pkg_dir / f"{name}.py").exists() or (pkg_dir / name / "__init__.py").exists()


def _init(root: Path, dotted: str) -> Path:
    return root.joinpath(*dotted.split(".")[1:], "__init__.py")


# --------------------------------------------------------------------------- the checks
# Each is a function of a package root, so that test_the_checks_can_fail runs the very
# same code on a planted package.

def undocumented_names(root: Path) -> list[str]:
    """Face names missing from their face's docstring (as ``name``), and faces whose
    docstring lists names without saying what they are (``- ``names``: description``)."""
    bad = []
    for pkg in _packages(root):
        init = _init(root, pkg)
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        subs, attrs = _face_spec(init)
        for name in subs + [n for names in attrs.values() for n in names]:
            if f"``{name}``" not in doc:
                bad.append(f"{pkg}: {name} not in the docstring")
        items = []   # a bullet and its indented continuation lines
        for line in doc.splitlines():
            if line.startswith("- "):
                items.append(line)
            elif items and line.startswith("  "):
                items[-1] += " " + line.strip()
        bad += [f"{pkg}: {item!r} has no description" for item in items
                if item.startswith("- ``") and not item.partition(": ")[2].strip()]
    return bad


def shadowed_names(root: Path) -> list[str]:
    """Exported attributes named like a module of their package, and exported submodules
    or source modules that do not exist."""
    bad = []
    for pkg in _packages(root):
        init = _init(root, pkg)
        subs, attrs = _face_spec(init)
        for sub in subs + list(attrs):
            if not _is_module(init.parent, sub):
                bad.append(f"{pkg}: no module {sub}")
        for names in attrs.values():
            bad += [f"{pkg}: {n} is also a module of the package" for n in names
                    if _is_module(init.parent, n)]
    return bad


def inner_imports(root: Path, callers=CALLERS, faced=FACED) -> list[str]:
    """Imports in the callers of a module of a faced layer that is not a package, or of a
    name a face does not export."""
    top = root.name
    faced_prefixes = tuple(f"{top}.{f}" for f in faced)

    def pkg_dir(dotted: str) -> Path:
        return root.joinpath(*dotted.split(".")[1:])

    def is_pkg(dotted: str) -> bool:
        return (pkg_dir(dotted) / "__init__.py").exists()

    bad = []
    for area in callers:
        for path in sorted((root / area).rglob("*.py")):
            rel = str(path.relative_to(root.parent))
            me = ".".join(path.relative_to(root.parent).with_suffix("").parts)
            for node in ast.walk(ast.parse(path.read_text(), rel)):
                if isinstance(node, ast.Import):
                    bad += [f"{rel}:{node.lineno} import {a.name}" for a in node.names
                            if a.name.startswith(faced_prefixes) and not is_pkg(a.name)]
                    continue
                if not isinstance(node, ast.ImportFrom):
                    continue
                base = node.module or ""
                if node.level:
                    parts = me.split(".")[:-node.level]
                    base = ".".join(parts + ([base] if base else []))
                if not (base + ".").startswith(tuple(p + "." for p in faced_prefixes)):
                    continue
                if not is_pkg(base):
                    bad.append(f"{rel}:{node.lineno} from {base} import ...")
                    continue
                subs, attrs = _face_spec(pkg_dir(base) / "__init__.py")
                exported = set(subs) | {n for names in attrs.values() for n in names}
                for a in node.names:
                    if a.name not in exported and not is_pkg(f"{base}.{a.name}"):
                        bad.append(f"{rel}:{node.lineno} {a.name} is not on the face "
                                   f"of {base}")
    return bad


# --------------------------------------------------------------------------- the tests
@pytest.mark.parametrize("pkg", _packages())
def test_every_exported_name_resolves(pkg):
    """Each name of the face is the object its module defines under that name (or the
    submodule itself), and ``dir()`` lists exactly ``__all__``."""
    face = importlib.import_module(pkg)
    subs, attrs = _face_spec(_init(PKG, pkg))
    assert subs or attrs, f"{pkg} has no face"
    assert sorted(face.__all__) == sorted(subs + [n for v in attrs.values() for n in v])
    if pkg in STDLIB_FACES:
        assert not attrs      # a plain face exports modules only (no __getattr__)
    else:
        assert sorted(dir(face)) == sorted(face.__all__)
    for sub in subs:
        module = importlib.import_module(f"{pkg}.{sub}")    # plain faces: imported here
        assert getattr(face, sub) is module, sub
    for sub, names in attrs.items():
        module = importlib.import_module(f"{pkg}.{sub}")
        for name in names:
            assert getattr(face, name) is getattr(module, name), f"{pkg}.{name}"
    with pytest.raises(AttributeError):
        face.no_such_name_on_any_face


def test_importing_the_faces_loads_none_of_their_modules():
    """A fresh process imports every face: afterwards only packages (and the discovery
    default the top-level package applies, runtime.rosenv) are loaded, and no heavy
    library."""
    code = ("import importlib, json, sys\n"
            f"pkgs = {_packages()!r}\n"
            "for p in pkgs: importlib.import_module(p)\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('gear_twin', 'numpy', 'scipy', 'yaml', 'matplotlib', 'rclpy', 'mcap'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    loaded = set(json.loads(out.stdout))
    assert loaded - set(_packages()) == {"gear_twin.runtime.rosenv"}


def test_the_stdlib_faces_need_no_dependency():
    """Without site-packages (``python -S``: no lazy_loader, no numpy) the plain faces
    import, and an example run that way ends in its one-line hint (exit 2), not in a
    traceback of a face."""
    code = "import importlib; [importlib.import_module(p) for p in %r]" % (STDLIB_FACES,)
    out = subprocess.run([sys.executable, "-S", "-B", "-c", code], capture_output=True,
                         text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 0, out.stderr
    out = subprocess.run([sys.executable, "-S", "-B", "-m", "gear_twin.examples.custom_sweep"],
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 2, out.stderr
    assert out.stderr.startswith("custom_sweep: error: No module named "), out.stderr
    assert "Traceback" not in out.stderr


def test_every_face_documents_its_names():
    bad = undocumented_names(PKG)
    assert not bad, bad


@pytest.mark.parametrize("pkg", _packages())
def test_every_exported_function_and_class_has_a_docstring(pkg):
    face = importlib.import_module(pkg)
    if pkg in STDLIB_FACES:      # their names are modules the import system loads
        for n in face.__all__:
            importlib.import_module(f"{pkg}.{n}")
    missing = [n for n in face.__all__
               if (inspect.isclass(o := getattr(face, n)) or inspect.isfunction(o)
                   or isinstance(o, types.ModuleType)) and not inspect.getdoc(o)]
    assert not missing, missing


def test_no_exported_name_is_shadowed_by_a_module():
    bad = shadowed_names(PKG)
    assert not bad, bad


def test_the_callers_import_only_the_faces():
    bad = inner_imports(PKG)
    assert not bad, (f"{len(bad)} imports of inner modules (scripts/use_faces.py rewrites "
                     "what the faces export):\n" + "\n".join(bad))


_FACE = '''"""A face.

- ``inner`` (module), ``thing``: what it is
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__, submodules=["inner"], submod_attrs={"inner": ["thing"]})
'''


def _planted(tmp_path: Path, face: str, caller: str) -> Path:
    root = tmp_path / "gear_twin"
    for d in ("core", "cli", "report", "benchmarks"):
        (root / d).mkdir(parents=True)
        (root / d / "__init__.py").write_text('"""A package."""\n')
    (root / "__init__.py").write_text('"""The top."""\n')
    (root / "core" / "__init__.py").write_text(face)
    (root / "core" / "inner.py").write_text('"""Inner."""\nthing = 1\n')
    (root / "cli" / "cmd.py").write_text(caller)
    return root


def test_the_checks_can_fail(tmp_path):
    """The clean planted package passes each check; each planted violation is found."""
    clean = _planted(tmp_path / "clean", _FACE, "from gear_twin.core import inner, thing\n")
    assert undocumented_names(clean) == []
    assert shadowed_names(clean) == []
    assert inner_imports(clean) == []

    for caller, what in [("from gear_twin.core.inner import thing\n", "from gear_twin.core.inner"),
                         ("import gear_twin.core.inner\n", "import gear_twin.core.inner"),
                         ("def run():\n    from ..core.inner import thing\n",
                          "from gear_twin.core.inner"),
                         ("from gear_twin.core import other\n", "other is not on the face")]:
        root = _planted(tmp_path / str(abs(hash(caller))), _FACE, caller)
        found = inner_imports(root)
        assert len(found) == 1 and what in found[0], (caller, found)

    undocumented = _planted(tmp_path / "undoc", _FACE.replace("``thing``", "thing"), "")
    assert undocumented_names(undocumented) == ["gear_twin.core: thing not in the docstring"]
    bare = _planted(tmp_path / "bare", _FACE.replace(": what it is", ":"), "")
    assert len(undocumented_names(bare)) == 1

    shadow = _planted(tmp_path / "shadow", _FACE.replace('["thing"]', '["thing", "inner"]')
                      .replace("``thing``", "``thing``, ``inner``"), "")
    assert shadowed_names(shadow) == ["gear_twin.core: inner is also a module of the package"]
    ghost = _planted(tmp_path / "ghost", _FACE.replace('submodules=["inner"]',
                                                       'submodules=["inner", "gone"]'), "")
    assert shadowed_names(ghost) == ["gear_twin.core: no module gone"]


def test_use_faces_script_rewrites_a_planted_caller(tmp_path):
    """scripts/use_faces.py turns the planted inner imports into one sorted face import
    that the AST check accepts, leaves what the face lacks (and says so), and changes
    nothing on a second run."""
    spec = importlib.util.spec_from_file_location("use_faces", ROOT / "scripts" / "use_faces.py")
    use_faces = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(use_faces)
    caller = ("import os\n"
              "from gear_twin.core.inner import thing as t\n"
              "from gear_twin.core import inner\n"
              "\n"
              "def run():\n"
              "    from gear_twin.core.inner import missing\n"
              "    return os, t, inner, missing\n")
    root = _planted(tmp_path, _FACE, caller)
    cmd = root / "cli" / "cmd.py"
    left = use_faces.rewrite(cmd, tmp_path)
    assert left == [f"{cmd}:6 gear_twin.core.inner missing"]
    text = cmd.read_text()
    assert text.splitlines()[1:3] == ["from gear_twin.core import inner, thing as t", ""]
    assert inner_imports(root) == ["gear_twin/cli/cmd.py:5 from gear_twin.core.inner import ..."]
    ast.parse(text)
    assert use_faces.rewrite(cmd, tmp_path) == [f"{cmd}:5 gear_twin.core.inner missing"]
    assert cmd.read_text() == text
