"""Optimisation: the objective (Eq. 34), its evaluators, the GA and the studies around it.

``schemes`` and ``uncertainty`` are exported as modules (``schemes.run``,
``uncertainty.study``, ``uncertainty.PARAMETERS``: names that need their module to read),
``robust`` as the module (its switch ``robust.LEAN_NODES``).

The public face of ``gear_twin.core.optimize``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``Condition``, ``EvaluationContext``, ``SyntheticProvider``, ``TvmsProvider``,
  ``evaluate``, ``make_conditions``: working conditions, Eq. 34 and its context
- ``Evaluator``: serial / process pool / Dask back ends
- ``optimize``: the pymoo GA over (tip relief, crown)
- ``optimize_pareto``, ``parse_objectives``, ``scalar_point``, ``OBJECTIVES``: the NSGA-II
  front of RMS / contact pressure / LTE
- ``robust`` (module), ``RobustObjective``: Eq. 34 over misalignment x ISO 1328 tolerances
- ``Verifier``, ``verify``: the GA's top candidates re-ranked on the fine grid / FE
- ``evaluate_as_measured``: a measured flank evaluated like a design
- ``duty_context``, ``duty_objective``, ``duty_cycle_points``, ``evaluate_duty_cycle``,
  ``optimize_duty_cycle``, ``duty_cycle_map``, ``finer_map``, ``map_grid``, ``x_map``: the
  duty map -> Eq. 34 conditions, its optimum and its X map
- ``schemes`` (module), ``table4``: the Table 3 / Table 4 analogues
- ``uncertainty`` (module), ``designs_from_rows``: the recommendation under the unpublished
  parameters
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["schemes", "uncertainty", "robust"],
    submod_attrs={
        "objective": ["Condition", "EvaluationContext", "SyntheticProvider", "TvmsProvider",
                      "evaluate", "make_conditions"],
        "evaluator": ["Evaluator"],
        "ga": ["optimize"],
        "pareto": ["optimize_pareto", "parse_objectives", "scalar_point", "OBJECTIVES"],
        "robust": ["RobustObjective"],
        "verification": ["Verifier", "verify"],
        "measured": ["evaluate_as_measured"],
        "duty_cycle": ["duty_context", "duty_objective", "duty_cycle_points",
                       "evaluate_duty_cycle", "optimize_duty_cycle", "duty_cycle_map", "finer_map",
                       "map_grid", "x_map"],
        "schemes": ["table4"],
        "uncertainty": ["designs_from_rows"],
    },
)
