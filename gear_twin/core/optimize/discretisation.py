"""The second (finer) LTCA grid on which an objective's discretisation error is estimated.

The LTCA grid is ``ltca.positions_per_mesh_cycle`` × ``ltca.points_per_contact_line``
(:mod:`gear_twin.core.contact.contact_grid`). With the rolling cells and the partial
contact of a cell (docs/ltca-tvms.md §5) the objective converges in the cells per line
without the oscillation of the fixed grid, so the difference to a grid with twice the
cells per line (the same positions: they hardly matter at 48, §5) is an estimate of the
default grid's error:

    error = |X(fine) − X(grid)|,   relative_error = error / X(fine).

This module holds only the grid rule; the one estimator of a value's error is
:func:`gear_twin.core.optimize.verification.objective_with_error` (it uses
:func:`fine_grid` unless ``verification.fine_*`` set the second grid).

* :func:`grid_of` — (positions, cells per line) of a config;
* :func:`fine_grid` — the second grid of a config: (positions, min(2 × cells, 200)), or
  the grid given (refused when it is not finer).

Cost of the estimate: one evaluation at the fine grid, ~6× a candidate at the default
48 × 48 (48 × 96: about twice the cells per position, and the solver's cost grows with
their square).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> fine_grid(load_config())
(48, 96)
>>> fine_grid(load_config(), (48, 64))
(48, 64)
"""
from __future__ import annotations

from gear_twin.errors import GearTwinError

#: the most cells per contact line of the config (``ltca.points_per_contact_line``)
MAX_POINTS = 200


def grid_of(cfg) -> tuple[int, int]:
    """(positions per mesh cycle, cells per contact line) of the config."""
    return (int(cfg.ltca.positions_per_mesh_cycle), int(cfg.ltca.points_per_contact_line))


def fine_grid(cfg, grid: tuple[int, int] | None = None) -> tuple[int, int]:
    """The second grid: ``grid`` if given, else the config's positions and twice its
    cells per line (at most :data:`MAX_POINTS`). GearTwinError if it is not finer."""
    n, m = grid_of(cfg)
    out = (n, min(2 * m, MAX_POINTS)) if grid is None else (int(grid[0]), int(grid[1]))
    if out[0] < n or out[1] < m or out == (n, m):
        raise GearTwinError(f"fine grid = {out[0]} x {out[1]}: must be finer than the "
                            f"config's {n} x {m} (ltca.positions_per_mesh_cycle x "
                            f"ltca.points_per_contact_line)")
    return out
