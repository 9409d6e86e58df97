"""Everything the README and the docs name exists: files and folders (markdown links and
`code` paths), modules (``gear_twin.…``, importable; a trailing attribute must exist),
``gear-twin <command>`` sub-commands (registered in ``cli.main.COMMANDS``), ``ros2 run
gear_twin <node>`` entry points (in setup.py) and ``make <target>`` targets (in the
Makefile).

Exact checks (a name exists or it does not). What a note names that the project creates
at run time (``bags/…``, ``reports/…``, ``install/…`` of ``colcon build``, ``/tmp/…``) or
that is a placeholder (``<file>``, ``…``, ``*``) is not a path of the repository and is
left out by :func:`_is_repo_path`; each such rule is stated there.
"""
from __future__ import annotations

import importlib
import importlib.util
import re
from pathlib import Path

import pytest

from gear_twin.cli.main import COMMANDS

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]

#: top-level folders of the repository and of the package: a `code` path starting with one
#: of them names a file or folder here; others (``rig/gratings``, ``sensor_msgs/JointState``,
#: ``N/m``, ``wltp/cycles/class3.py`` of another package) are not repository paths
_TOP = {p.name for p in ROOT.iterdir() if p.is_dir() and p.name not in (".venv", ".git")}
_PKG = {p.name for p in (ROOT / "gear_twin").iterdir() if p.is_dir() or p.suffix == ".py"}
#: written at run time or at install time (``colcon build``, ``pip install``)
_GENERATED = ("bags/", "reports/", "install/", "build/", "log/", "gear_twin/_config")
_LINK = re.compile(r"\]\(([^)\s]+)\)")
_CODE = re.compile(r"`([^`\n]+)`")
_MODULE = re.compile(r"\bgear_twin(?:\.[A-Za-z_]\w*)+")
_COMMAND = re.compile(r"\bgear-twin ([a-z][a-z-]*)")
_NODE = re.compile(r"ros2 run gear_twin ([a-z_]+)")
_MAKE = re.compile(r"`make ([a-z][a-z-]*)")
_SOURCE = (".py",)
#: where a bare source file name is looked for
_SEARCHED = ("gear_twin", "test", "scripts", "launch", "config", "docs")


def _is_repo_path(token: str) -> bool:
    """A `code` word that names a file or folder of the repository: ``a/b…`` whose first
    part is a top-level folder of the repository or of the package (``core/pair.py``), or
    a bare ``name.py``; no placeholder (<…>, …, *, {…}), not generated
    (:data:`_GENERATED`). Bare names of other kinds (``metadata.yaml``, ``kchart.png``)
    and ``sheet.md`` are files a command writes or a user gives."""
    token = token.rstrip(".,;:")
    if not token or any(c in token for c in "<>…*{}|=,:'\"()[]$~") or token[0] in "-/.":
        return False
    if token.startswith(_GENERATED) or _MODULE.fullmatch(token):
        return False
    if "/" in token:
        return token.split("/")[0] in _TOP | _PKG
    return token.endswith(_SOURCE)


def _exists(token: str, doc: Path) -> bool:
    """Relative to the repository, the package, the note's folder, test/ or docs/; a
    module path may leave out ``.py`` (``runtime/jitcache``) or name an attribute after it
    (``nodes/spin.spin_main``); a bare source file name may sit in any folder."""
    token = token.rstrip("/.,;:").split("#")[0]
    if not token:
        return True
    bases = [ROOT, ROOT / "gear_twin", doc.parent, ROOT / "test", ROOT / "docs"]
    stem = token.rsplit(".", 1)[0]
    candidates = {token, token + ".py", stem + ".py"}
    if any((b / c).exists() for b in bases for c in candidates):
        return True
    if "/" not in token:
        return any(any((ROOT / d).rglob(token)) for d in _SEARCHED)
    return False


def _module_exists(dotted: str) -> bool:
    """``gear_twin.a.b`` importable, or ``gear_twin.a.b.Name`` an attribute of one. A
    dotted name whose second part is no module or sub-package of gear_twin is a bag
    metadata key (``gear_twin.teeth``, ``gear_twin.namespace``), not a module name."""
    parts = dotted.split(".")
    if parts[1] not in {Path(n).stem for n in _PKG}:
        return True
    for n in range(len(parts), 0, -1):
        mod = ".".join(parts[:n])
        try:
            spec = importlib.util.find_spec(mod)
        except ModuleNotFoundError:
            spec = None
        if spec is None:
            continue
        obj = importlib.import_module(mod)
        for attr in parts[n:]:
            if not hasattr(obj, attr):
                return False
            obj = getattr(obj, attr)
        return True
    return False


def _setup_nodes() -> set[str]:
    text = (ROOT / "setup.py").read_text()
    return set(re.findall(r"'([a-z_]+) = gear_twin\.nodes\.", text))


def _make_targets() -> set[str]:
    return set(re.findall(r"^([a-z][a-z-]*):", (ROOT / "Makefile").read_text(), re.M))


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_named_files_exist(doc):
    text = doc.read_text()
    missing = []
    for target in _LINK.findall(text):
        if target.startswith(("http://", "https://", "mailto:", "#")):
            continue
        if not _exists(target, doc):
            missing.append(f"link {target}")
    for token in _CODE.findall(text):
        for word in token.split():
            if _is_repo_path(word) and not _exists(word, doc):
                missing.append(f"path {word}")
    assert not missing, f"{doc.name} names what is not there: {sorted(set(missing))}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_named_modules_exist(doc):
    missing = sorted({m for m in _MODULE.findall(doc.read_text()) if not _module_exists(m)})
    assert not missing, f"{doc.name} names modules that do not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_named_commands_nodes_and_targets_exist(doc):
    text = doc.read_text()
    bad = [f"gear-twin {c}" for c in _COMMAND.findall(text) if c not in COMMANDS]
    bad += [f"ros2 run gear_twin {n}" for n in _NODE.findall(text) if n not in _setup_nodes()]
    bad += [f"make {t}" for t in _MAKE.findall(text) if t not in _make_targets()]
    assert not bad, f"{doc.name} names what is not registered: {sorted(set(bad))}"


def test_the_checks_can_fail(tmp_path):
    """Each check sees a planted name that does not exist."""
    assert not _exists("gear_twin/no_such_file.py", ROOT / "README.md")
    assert not _module_exists("gear_twin.core.no_such_module")
    assert not _module_exists("gear_twin.cli.commands.no_such_command")
    assert not _module_exists("gear_twin.core.pair.NoSuchClass")
    assert _module_exists("gear_twin.core.pair.GearPair")
    assert "no-such-command" not in COMMANDS and "geometry" in COMMANDS
    assert "grating_bridge" in _setup_nodes() and "no_such_node" not in _setup_nodes()
    assert "test" in _make_targets() and "no-such-target" not in _make_targets()
    assert _is_repo_path("gear_twin/core/pair.py") and not _is_repo_path("bags/demo-sweep")
    assert _is_repo_path("core/no_such.py") and not _exists("core/no_such.py", ROOT / "x.md")
    assert _exists("runtime/jitcache", ROOT / "x.md") and _exists("nodes/spin.spin_main",
                                                                  ROOT / "x.md")


def test_readme_commands_table_lists_every_command():
    """The README's commands table names each registered sub-command once, and nothing
    else (its first column: `name …`, two commands joined by " / ")."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Commands", 1)[1].split("\n## ", 1)[0]
    named = []
    for row in re.findall(r"^\| (`[^|]+(?:\\\|[^|]+)*`(?: / `[^`]+`)*) \|", section, re.M):
        named += [cell.strip("`").split()[0] for cell in row.split(" / ")]
    assert sorted(named) == sorted(COMMANDS)
