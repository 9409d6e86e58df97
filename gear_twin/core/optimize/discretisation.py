"""The Eq. 34 objective with its discretisation error, from a second (finer) LTCA grid.

The LTCA grid is ``ltca.positions_per_mesh_cycle`` × ``ltca.points_per_contact_line``
(:mod:`gear_twin.core.contact.contact_grid`). With the rolling cells and the partial
contact of a cell (docs/ltca-tvms.md §5) the objective converges in the cells per line
without the oscillation of the fixed grid, so the difference to a grid with twice the
cells per line (the same positions: they hardly matter at 48, §5) is an estimate of the
default grid's error:

    error = |X(fine) − X(grid)|,   relative_error = error / X(fine).

API (for the optimizer's verification, the JSON, the report and the status rows):

* :func:`fine_grid` — the second grid of a config: (positions, min(2 × cells, 200)), or
  the grid given;
* :func:`objective_with_error` — one candidate at the context's grid and at the fine
  grid (robust contexts: the robust mean on both), an :class:`ObjectiveWithError`;
* :func:`fine_context` — the context at the fine grid, to evaluate many candidates
  (build it once: the fine compliance is the expensive part).

Cost: one evaluation at the fine grid, ~6× a candidate at the default 48 × 48 (48 × 96:
about twice the cells per position, and the solver's cost grows with their square).

Example
-------
>>> from gear_twin.config.loader import load_config
>>> fine_grid(load_config())
(48, 96)
>>> fine_grid(load_config(), (48, 64))
(48, 64)
"""
from __future__ import annotations

from dataclasses import dataclass

from gear_twin.core.optimize.objective import EvaluationContext, TvmsProvider, evaluate
from gear_twin.errors import GearTwinError

#: the most cells per contact line of the config (``ltca.points_per_contact_line``)
MAX_POINTS = 200


@dataclass(frozen=True)
class ObjectiveWithError:
    """The objective (m/s²) at the context's grid, at the fine grid, and the estimated
    discretisation error of the former (m/s² and relative to the fine value)."""

    objective: float
    fine_objective: float
    error: float
    relative_error: float
    grid: tuple[int, int]
    fine_grid: tuple[int, int]

    def to_dict(self) -> dict:
        """The JSON fields (units in the names)."""
        return {"objective_m_s2": self.objective, "fine_objective_m_s2": self.fine_objective,
                "discretisation_error_m_s2": self.error,
                "discretisation_error_rel": self.relative_error,
                "grid": list(self.grid), "fine_grid": list(self.fine_grid)}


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


def fine_context(ctx: EvaluationContext, grid: tuple[int, int] | None = None
                 ) -> EvaluationContext:
    """``ctx`` at the fine grid (same config, conditions and robust objective)."""
    if not isinstance(ctx.provider, TvmsProvider):
        raise GearTwinError("discretisation error: needs the LTCA stiffness provider "
                            f"(the context has {type(ctx.provider).__name__})")
    n, m = fine_grid(ctx.cfg, grid)
    pair = ctx.pair.with_discretisation(n, m)
    out = EvaluationContext.from_config(ctx.cfg, conditions=ctx.conditions, pair=pair)
    return out if ctx.robust is None else out.with_robust(ctx.robust)


def objective_with_error(mod, ctx: EvaluationContext, fine: EvaluationContext | None = None,
                         grid: tuple[int, int] | None = None) -> ObjectiveWithError:
    """The objective of ``mod`` (anything :func:`evaluate` takes) at ``ctx``'s grid and
    at the fine grid (``fine``: a context from :func:`fine_context`, else one is built
    from ``grid`` / :func:`fine_grid`)."""
    fine = fine or fine_context(ctx, grid)
    x = float(evaluate(mod, ctx).objective)
    xf = float(evaluate(mod, fine).objective)
    err = abs(xf - x)
    pc = ctx.pair.compliance.grid
    pf = fine.pair.compliance.grid
    return ObjectiveWithError(
        objective=x, fine_objective=xf, error=err,
        relative_error=err / abs(xf) if xf else float("inf"),
        grid=(pc.n_positions, pc.points_per_line), fine_grid=(pf.n_positions, pf.points_per_line))
