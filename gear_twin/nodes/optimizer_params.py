"""The parameters of the ``optimizer`` node, each declared once in :data:`PARAMETERS`
(name, type, default, range, unit, help, the request of the core it belongs to).

The defaults come from the config's experiment plan
(:meth:`~gear_twin.core.rig.experiment.ExperimentPlan.from_config`). The node derives
from the same table the :class:`~gear_twin.core.rig.experiment.ExperimentPlan` fields
(group ``plan``), the :class:`~gear_twin.core.rig.conductor.ConductSettings` (``conduct``)
and the :class:`~gear_twin.core.rig.experiment.GaSettings` (``ga``) it hands the core
(:func:`gear_twin.nodes.params.request`), and the parameter a core error names
(:data:`PARAMETER_OF_QUANTITY`: ``loads contains 0`` -> ``loads_Nm contains 0``).
"""
from __future__ import annotations

from gear_twin.core.rig import LOAD_RANGE_NM, MODES, SPEED_RANGE_RPM
from gear_twin.nodes.params import Param, quantity_names

(_T_LO, _T_HI), (_N_LO, _N_HI) = LOAD_RANGE_NM, SPEED_RANGE_RPM


def _or_none(value):
    """0 / '' -> None (all cores, no scheduler)."""
    return value or None


#: read before the others: the config their defaults come from
CONFIG_FILE = Param('config_file', 'string', '', 'gear_twin config YAML (empty: embedded '
                    'default): schemes, working range, GA settings', read_only=True)
PARAMETERS: tuple[Param, ...] = (
    CONFIG_FILE,
    Param('mode', 'string', lambda plan: plan.mode, 'what ~/start_sweep runs',
          choices=MODES),
    Param('autostart', 'bool', False, 'start the mode as soon as the graph is up'),
    Param('exit_when_done', 'bool', False, 'end the process when the experiment is done '
          '(status 0: every row measured, 1: otherwise)', read_only=True),
    Param('schemes', 'string[]', lambda plan: list(plan.schemes),
          'config schemes of the sweep', group='plan'),
    Param('modifications', 'double[]', [], 'extra modifications of the sweep as flat a, b '
          'pairs [a1, b1, a2, b2, ...]', group='plan'),
    Param('loads_Nm', 'double[]', lambda plan: list(plan.loads_Nm),
          'pinion torques of the sweep (N m)', _T_LO, _T_HI, 'N m', group='plan',
          quantity='loads'),
    Param('speeds_rpm', 'double[]', lambda plan: list(plan.speeds_rpm),
          'pinion speeds of the sweep (rpm)', _N_LO, _N_HI, 'rpm', group='plan',
          quantity='speeds'),
    Param('settle_periods', 'integer', 20, 'least mesh periods after a change before the '
          'periodic test', 0, 1_000_000, group='conduct'),
    Param('settle_window', 'integer', 3, 'successive period RMS changes that must stay '
          'within settle_tol', 1, 1000, group='conduct'),
    Param('settle_tol', 'double', 1e-4, 'relative agreement of successive period RMS '
          'values', 0.0, 1.0, group='conduct'),
    Param('max_settle_periods', 'integer', 5000, 'most mesh periods to wait for the '
          'periodic state', 1, 100_000_000, group='conduct'),
    Param('collect_periods', 'integer', lambda plan: plan.collect_periods,
          'mesh periods over which the RMS is taken', 1, 100_000_000, group='plan'),
    Param('lte_scheme', 'string', lambda plan: plan.lte_scheme, 'LTE experiment scheme',
          group='plan'),
    Param('lte_torque_Nm', 'double', lambda plan: plan.lte_torque_Nm,
          'LTE experiment torque (N m)', _T_LO, _T_HI, 'N m', group='plan',
          quantity='lte_torque'),
    Param('lte_speed_rpm', 'double', lambda plan: plan.lte_speed_rpm,
          'LTE experiment speed (rpm)', _N_LO, _N_HI, 'rpm', group='plan',
          quantity='lte_speed'),
    Param('lte_revolutions', 'double', lambda plan: plan.lte_revolutions,
          'gear revolutions of the LTE run', 0.01, 1e6, group='plan'),
    Param('ga_population', 'integer', lambda plan: plan.ga.population, 'GA population',
          2, 100_000, group='ga', field='population', quantity='population'),
    Param('ga_generations', 'integer', lambda plan: plan.ga.generations, 'GA generations',
          1, 100_000, group='ga', field='generations', quantity='generations'),
    Param('ga_seed', 'integer', lambda plan: plan.ga.seed, 'GA seed', 0, 2**31 - 1,
          group='ga', field='seed', quantity='seed'),
    Param('ga_backend', 'string', 'serial', 'GA evaluator back end',
          choices=('serial', 'pool', 'dask'), group='ga', field='backend'),
    Param('ga_workers', 'integer', 0, 'pool workers (0: all cores)', 0, 1024, group='ga',
          field='workers', to_core=_or_none),
    Param('ga_scheduler', 'string', '', 'dask scheduler address (ga_backend dask)',
          group='ga', field='scheduler', to_core=_or_none),
    Param('service_timeout_s', 'double', 60.0, 'wall seconds to wait for a service or a '
          'node\'s progress', 0.1, 3600.0, 's'),
    Param('max_retries', 'integer', 2, 'retries of a step whose operating point someone '
          'else changed', 0, 100, group='conduct'),
    Param('step_timeout_s', 'double', 600.0, 'wall seconds a step may take before it fails '
          'with a row error', 1.0, 1e6, 's', group='conduct'),
    Param('use_estimator', 'bool', True, 'reset the LTE estimator per step and put its '
          'summary in the rows', group='conduct'),
    *(Param(name, 'string', default, f'name of the {what} node', read_only=True)
      for name, default, what in (('dynamics_node', 'gear_dynamics', 'dynamics'),
                                  ('motor_node', 'motor_torque', 'motor'),
                                  ('estimator_node', 'lte_estimator', 'estimator'))),
)

#: the core's keys -> this node's parameter names (where they differ)
PARAMETER_OF_QUANTITY = {q: n for q, n in quantity_names(PARAMETERS).items() if q != n}
