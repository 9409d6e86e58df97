"""The demo's GA results saved for a later report: ``<report folder>/schemes.json``.

``gear-twin demo`` writes its schemes result (Table 3 / Table 4 analogues, the verified
optima, the claim's verdict: :meth:`gear_twin.core.optimize.schemes.SchemesResult.to_dict`)
next to its report; ``gear-twin report --schemes-json reports/demo/schemes.json`` (or
the JSON of ``gear-twin schemes --json``) then builds the report from it instead of
running the GAs again, which is what makes a full report take seconds instead of minutes.

The file records the config it was computed for (source and working conditions); reading
it for a config with other working conditions is refused in one line, so a report never
shows optima of another load range.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any
from collections.abc import Mapping

from gear_twin.errors import DataError
from gear_twin.report.html import jsonable
from gear_twin.runtime.securefile import atomic_write, load_json

#: the file name next to the demo's report
SCHEMES_JSON = "schemes.json"
#: the largest schemes JSON read (bytes)
MAX_BYTES = 16 << 20


def _conditions(cfg) -> list[list[float]]:
    op = cfg.operating
    return [sorted(float(v) for v in op.loads), sorted(float(v) for v in op.speeds_rpm)]


def write_schemes_json(path: Path, cfg, result: Mapping[str, Any]) -> None:
    """Write ``result`` with the config's source and working conditions (atomically)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    doc = {"config": cfg.source, "operating": _conditions(cfg), **jsonable(dict(result))}
    atomic_write(Path(path), json.dumps(doc, indent=1).encode("utf-8"))


def read_schemes_json(path, cfg, option: str = "--schemes-json") -> dict:
    """A saved schemes result for ``cfg``: its ``table3`` rows must be there, and its
    working conditions (when recorded) those of ``cfg``; DataError naming ``option``."""
    doc = load_json(path, MAX_BYTES, option)
    rows = doc.get("table3") if isinstance(doc, dict) else None
    if not isinstance(rows, list) or not rows or not all(
            isinstance(r, dict) and {"name", "a", "b"} <= set(r) for r in rows):
        raise DataError(f"{option} = {str(path)!r}: has no table3 rows with name, a, b (the "
                        f"output of `gear-twin schemes --json` or the demo's {SCHEMES_JSON})")
    rec = doc.get("operating")
    if rec is not None and rec != _conditions(cfg):
        raise DataError(f"{option} = {str(path)!r}: computed for loads {rec[0]} N m at "
                        f"{rec[1]} rpm, the config has {_conditions(cfg)[0]} at "
                        f"{_conditions(cfg)[1]}")
    return doc
