"""Rewrite imports of inner modules into imports of the packages' public faces.

    .venv/bin/python scripts/use_faces.py [FILE_OR_FOLDER ...]

Default: gear_twin/cli, report, benchmarks, analysis, nodes, pipeline, examples (the callers
that test/test_public_faces.py holds to the faces). ``from gear_twin.core.pair import GearPair``
becomes ``from gear_twin.core import GearPair`` when the face of ``gear_twin.core``
exports ``GearPair`` from ``pair``; adjacent imports of the same face are merged, and a
block of face imports is sorted by face, its names constants / classes / functions. A
file's imports of its own package stay direct. What a face does not export is listed
(``file:line package.module name``) and left as written: add the name to that face (its
``lazy_loader.attach`` call and its docstring) or import its module from the face.
Exit status 1 when something was left, else 0.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ("gear_twin/cli", "gear_twin/report", "gear_twin/benchmarks", "gear_twin/analysis",
           "gear_twin/nodes", "gear_twin/pipeline", "gear_twin/examples")
#: the layers whose inner modules are rewritten
SCOPE = ("gear_twin.core", "gear_twin.config", "gear_twin.io", "gear_twin.analysis",
         "gear_twin.pipeline", "gear_twin.report", "gear_twin.nodes")
WIDTH = 100


def _is_pkg(name: str, root: Path) -> bool:
    return (root.joinpath(*name.split(".")) / "__init__.py").exists()


def _face(pkg: str, root: Path) -> dict[str, str]:
    """name -> submodule it comes from, of the face's ``lazy_loader.attach`` call."""
    tree = ast.parse((root.joinpath(*pkg.split(".")) / "__init__.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "attach":
            kw = {k.arg: ast.literal_eval(k.value) for k in node.keywords}
            return {a: m for m, names in (kw.get("submod_attrs") or {}).items() for a in names}
    return {}


def _alias(a: ast.alias) -> str:
    return a.name + (f" as {a.asname}" if a.asname else "")


def _target(node: ast.ImportFrom, me: str, root: Path):
    """(face, names) of a rewritable import, ("left", text) of one a face lacks, or None."""
    mod = node.module
    if node.level or not mod or not mod.startswith(SCOPE):
        return None
    if _is_pkg(mod, root):
        return None if me.startswith(mod + ".") else (mod, [_alias(a) for a in node.names])
    pkg, sub = mod.rsplit(".", 1)
    if me.startswith(pkg + "."):
        return None                       # a sibling of the same package: stays direct
    face = _face(pkg, root)
    lacking = [a.name for a in node.names if face.get(a.name) != sub]
    if lacking:
        return ("left", f"{mod} {', '.join(lacking)}")
    return (pkg, [_alias(a) for a in node.names])


def _sort_key(name: str):
    base = name.split(" as ")[0]
    return (0 if base.upper() == base else 1 if base[0].isupper() else 2, base)


def _render(indent: str, pkg: str, names: list[str]) -> str:
    one = f"{indent}from {pkg} import {', '.join(names)}"
    if len(one) <= WIDTH:
        return one
    lines, cur = [], f"{indent}from {pkg} import ("
    pad = " " * len(cur)
    for i, n in enumerate(names):
        piece = n + ("," if i < len(names) - 1 else ")")
        if len(cur) + len(piece) + 1 > WIDTH and not cur.endswith("("):
            lines.append(cur.rstrip())
            cur = pad + piece
        else:
            cur += ("" if cur.endswith("(") else " ") + piece
    lines.append(cur)
    return "\n".join(lines)


def rewrite(path: Path, root: Path = ROOT) -> list[str]:
    """Rewrite ``path`` (a file of the package below ``root``) in place; the imports
    left as written (``file:line what``)."""
    src = path.read_text()
    me = ".".join(path.resolve().relative_to(root.resolve()).with_suffix("").parts)
    tree = ast.parse(src, str(path))
    edits, left = [], []

    def flush(run):
        if not run:
            return
        mods = [node.module for node, _t in run]
        if all(_is_pkg(m, root) for m in mods) and len(set(mods)) == len(mods) and mods == sorted(mods):
            return                        # faces only, one statement each, sorted
        merged: dict[str, list[str]] = {}
        for _node, (pkg, names) in run:
            merged.setdefault(pkg, [])
            merged[pkg] += [n for n in names if n not in merged[pkg]]
        indent = " " * run[0][0].col_offset
        text = "\n".join(_render(indent, pkg, sorted(merged[pkg], key=_sort_key))
                         for pkg in sorted(merged))
        edits.append((run[0][0].lineno, run[-1][0].end_lineno, text))

    for owner in ast.walk(tree):
        for field in ("body", "orelse", "finalbody"):
            body = getattr(owner, field, None)
            if not isinstance(body, list):
                continue
            run: list = []
            for st in body:
                t = _target(st, me, root) if isinstance(st, ast.ImportFrom) else None
                if t and t[0] == "left":
                    left.append(f"{path}:{st.lineno} {t[1]}")
                    t = None
                if t and run and st.lineno == run[-1][0].end_lineno + 1:
                    run.append((st, t))
                    continue
                flush(run)
                run = [(st, t)] if t else []
            flush(run)
    if edits:
        lines = src.split("\n")
        for start, end, text in sorted(edits, reverse=True):
            lines[start - 1:end] = [text]
        path.write_text("\n".join(lines))
    return left


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    files = []
    for a in args or [str(ROOT / d) for d in DEFAULT]:
        p = Path(a)
        files += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    left = [line for f in files for line in rewrite(f)]
    for line in left:
        print(line)
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main())
