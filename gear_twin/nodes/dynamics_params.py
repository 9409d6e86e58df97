"""The parameters of ``gear_dynamics``, each declared once in :data:`PARAMETERS` (name,
type, default, range, unit, help, the plant request it belongs to).

:func:`declare_dynamics_params` declares them on the node and returns the config the
defaults come from (``config_file``); the node derives from the same table the names
that trigger each request of the plant (:data:`MODEL_PARAMS`, …), the requests
themselves (:func:`gear_twin.nodes.params.request`) and the parameter a core error
names (:data:`PARAMETER_OF_QUANTITY`); its validation stays in
:mod:`gear_twin.nodes.gear_dynamics`.
"""
from __future__ import annotations

from gear_twin.config import LEAD_SLOPE_MAX_UM, Config, load_config
from gear_twin.core import checked
from gear_twin.core.rig import MIN_SPEED_RPM, MIN_TORQUE_NM
from gear_twin.nodes.params import Param, declare, names_of, quantity_names
from gear_twin.limits import A_MAX
from gear_twin.units import from_um

#: descriptor bound of modification_b; the geometry's own limit (max_b) is checked too
B_LIMIT = 1.0

#: request groups: ``model`` rebuilds the dynamic model (ModelSettings), ``modification``
#: the TVMS (set_modification), ``grating`` the gratings (set_gratings), ``operating``
#: the operating point, ``plant`` an attribute of the plant set as it is
CONFIG_FILE = Param('config_file', 'string', '', 'gear_twin config YAML (empty: the '
                    'embedded default): pair, supports, damping, grating defaults',
                    group='model', field='config',
                    to_core=lambda v: checked(load_config(v or None)))
PARAMETERS: tuple[Param, ...] = (
    CONFIG_FILE,
    Param('scheme', 'string', lambda c: c.lte_experiment.scheme,
          'named modification of the config (scheme1..4, unmodified); empty: use '
          'modification_a / modification_b', group='modification'),
    Param('modification_a', 'double', 0.0, 'profile modification coefficient a (1/mm, '
          'Eq. 24), when scheme is empty', 0.0, A_MAX, '1/mm', group='modification',
          field='a'),
    Param('modification_b', 'double', 0.0, 'axial modification coefficient b (1/unit of '
          'modification.axial_length_unit, Eq. 27), when scheme is empty; the geometry '
          'admits less (gear_twin.core.flank.limits)', 0.0, B_LIMIT,
          '1/axial_length_unit', group='modification', field='b'),
    Param('modification_lead_slope_um', 'double', 0.0, 'lead slope correction C_beta (um '
          'over the face), when scheme is empty', -LEAD_SLOPE_MAX_UM,
          LEAD_SLOPE_MAX_UM, 'um', group='modification', field='lead_slope',
          to_core=lambda v: from_um(float(v))),
    Param('steps_per_mesh', 'integer', 48, 'integration steps per mesh cycle', 8, 1024,
          group='model'),
    Param('substeps', 'integer', 0, 'Magnus substeps per step (0: automatic from the '
          'highest natural frequency)', 0, 64, group='model',
          to_core=lambda v: int(v) or None),
    Param('mesh_damping_ratio', 'double', lambda c: c.dynamics.mesh_damping_ratio,
          'mesh damping ratio xi of Eq. 17', 0.0, 1.0, group='model',
          quantity='dynamics.mesh_damping_ratio'),
    Param('helix_projection', 'string', lambda c: c.dynamics.helix_projection,
          'helix angle of the mesh projection (Eq. 13)', choices=('base', 'reference'),
          group='model', quantity='dynamics.helix_projection'),
    Param('drive_source', 'string', 'topic', 'operating point from /rig/drive (topic) or '
          'from torque_Nm / speed_rpm', choices=('topic', 'parameters'), group='operating'),
    Param('torque_Nm', 'double', lambda c: c.lte_experiment.torque,
          'pinion torque when drive_source is parameters (N m)', MIN_TORQUE_NM, 2000.0,
          'N m', group='operating'),
    Param('speed_rpm', 'double', lambda c: c.lte_experiment.speed_rpm,
          'pinion speed when drive_source is parameters (rpm)', MIN_SPEED_RPM, 8500.0,
          'rpm', group='operating'),
    Param('initial', 'string', 'periodic', 'initial state: the periodic steady state or '
          'static equilibrium', choices=('periodic', 'static'), read_only=True,
          group='model'),
    Param('transient', 'bool', True, 'on a change of load, speed or modification carry '
          'the state on (the physical transient); false: restart at the new periodic '
          'state', group='plant'),
    Param('tvms_torque_step_Nm', 'double', 0.0, 'new TVMS curve only when the torque moved '
          'this much (0: always)', 0.0, 1000.0, 'N m', group='plant'),
    Param('grating_error', 'bool', True, 'add the gratings\' systematic error',
          group='grating', field='systematic'),
    Param('grating_noise', 'bool', True, 'add the gratings\' position noise',
          group='grating', field='noise'),
    Param('grating_quantise', 'bool', True, 'quantise to the interpolation step',
          group='grating', field='quantise'),
    Param('grating_accuracy_arcsec', 'double', lambda c: c.grating.accuracy_arcsec,
          '+- system accuracy of each grating (arcsec)', 0.0, 100.0, 'arcsec',
          group='grating', field='accuracy_arcsec', quantity='grating.accuracy_arcsec'),
    Param('grating_noise_arcsec', 'double', lambda c: c.grating.noise_arcsec,
          'position noise, 1 sigma (arcsec)', 0.0, 10.0, 'arcsec', group='grating',
          field='noise_arcsec', quantity='grating.noise_arcsec'),
    Param('grating_lines', 'integer', lambda c: c.grating.lines, 'lines per revolution',
          1, 10_000_000, group='grating', field='lines', quantity='grating.lines'),
    Param('grating_interpolation', 'integer', lambda c: c.grating.interpolation,
          'interpolation steps per signal period', 1, 1_000_000, group='grating',
          field='interpolation', quantity='grating.interpolation'),
    Param('grating_seed', 'integer', lambda c: c.grating.seed, 'seed of the grating errors',
          0, 2**31 - 1, group='grating', field='seed'),
    Param('batch_steps', 'integer', 256, 'most steps per timer tick', 1, 100_000),
    Param('real_time_factor', 'double', 0.0, 'simulated / wall time (0: as fast as the '
          'flow control allows)', 0.0, 1e9),
    Param('duration_s', 'double', 0.0, 'stop after this simulated time (0: run until shut '
          'down)', 0.0, 1e9, 's'),
    Param('status_every_mesh', 'integer', 1, 'mesh periods per /rig/dynamics/status '
          'message', 1, 1_000_000),
    Param('paused', 'bool', False, 'hold the simulation (time stops)'),
    Param('hold_at_s', 'double', 0.0, 'hold when the simulated time reaches this (0: no '
          'hold); the optimizer sets it to the end of a collection window', 0.0, 1e9, 's'),
    Param('publish_truth', 'bool', True, 'publish /rig/truth and /rig/loa_accel'),
)

#: parameters whose change rebuilds the dynamic model (and restarts the stepper)
MODEL_PARAMS = names_of(PARAMETERS, 'model')
MOD_PARAMS = names_of(PARAMETERS, 'modification')
OP_PARAMS = names_of(PARAMETERS, 'operating')
PLANT_PARAMS = names_of(PARAMETERS, 'plant')
GRATING_PARAMS = names_of(PARAMETERS, 'grating')
#: the node's parameter for a key a core error names (a config key, a request's field)
PARAMETER_OF_QUANTITY = {q: n for q, n in quantity_names(PARAMETERS).items() if q != n}
#: the core's keys of the modification request (the (a, b) check's ``a`` / ``b``)
PARAMETER_OF_FIELD = quantity_names(PARAMETERS, 'modification')


def declare_dynamics_params(node) -> Config:
    """Declare every gear_dynamics parameter on ``node``; the config of ``config_file``."""
    declare(node, [CONFIG_FILE])
    cfg = checked(load_config(node.get_parameter('config_file').value or None))
    declare(node, PARAMETERS[1:], cfg)
    return cfg
