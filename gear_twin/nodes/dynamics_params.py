"""The parameters of ``gear_dynamics`` (declarations, ranges, descriptions).

One function, :func:`declare_dynamics_params`, declares them on the node and returns the
config the defaults come from (``config_file``); the node's validation and application of
changes stay in :mod:`gear_twin.nodes.gear_dynamics`.
"""
from __future__ import annotations

from gear_twin.config.loader import LEAD_SLOPE_MAX_UM, load_config
from gear_twin.core.admissible import checked
from gear_twin.config.schema import Config
from gear_twin.core.flank.modification import A_MAX
from gear_twin.core.rig.plant import MIN_SPEED_RPM, MIN_TORQUE_NM
from gear_twin.nodes.params import bool_param, float_param, int_param, str_param

#: descriptor bound of modification_b; the geometry's own limit (max_b) is checked too
B_LIMIT = 1.0


def declare_dynamics_params(node) -> Config:
    """Declare every gear_dynamics parameter on ``node``; the config of ``config_file``."""
    str_param(node, 'config_file', '', 'gear_twin config YAML (empty: the embedded '
                'default): pair, supports, damping, grating defaults')
    cfg = checked(load_config(node.get_parameter('config_file').value or None))
    str_param(node, 'scheme', cfg.lte_experiment.scheme,
                'named modification of the config (scheme1..4, unmodified); empty: '
                'use modification_a / modification_b')
    float_param(node, 'modification_a', 0.0, 0.0, A_MAX,
                  'profile modification coefficient a (1/mm, Eq. 24), when scheme is empty')
    float_param(node, 'modification_b', 0.0, 0.0, B_LIMIT,
                  'axial modification coefficient b (1/unit of '
                  'modification.axial_length_unit, Eq. 27), when scheme is empty; the '
                  'geometry admits less (gear_twin.core.flank.physical.max_b)')
    float_param(node, 'modification_lead_slope_um', 0.0, -LEAD_SLOPE_MAX_UM,
                LEAD_SLOPE_MAX_UM, 'lead slope correction C_beta (um over the face, issue 12), '
                'when scheme is empty')
    int_param(node, 'steps_per_mesh', 48, 8, 1024, 'integration steps per mesh cycle')
    int_param(node, 'substeps', 0, 0, 64,
                'Magnus substeps per step (0: automatic from the highest natural frequency)')
    float_param(node, 'mesh_damping_ratio', cfg.dynamics.mesh_damping_ratio, 0.0, 1.0,
                  'mesh damping ratio xi of Eq. 17')
    str_param(node, 'helix_projection', cfg.dynamics.helix_projection,
                'helix angle of the mesh projection (Eq. 13)',
                choices=('base', 'reference'))
    str_param(node, 'drive_source', 'topic',
                'operating point from /rig/drive (topic) or from torque_Nm / speed_rpm',
                choices=('topic', 'parameters'))
    float_param(node, 'torque_Nm', cfg.lte_experiment.torque, MIN_TORQUE_NM, 2000.0,
                  'pinion torque when drive_source is parameters (N m)')
    float_param(node, 'speed_rpm', cfg.lte_experiment.speed_rpm, MIN_SPEED_RPM, 8500.0,
                  'pinion speed when drive_source is parameters (rpm)')
    str_param(node, 'initial', 'periodic', 'initial state: the periodic steady state '
                'or static equilibrium', choices=('periodic', 'static'), read_only=True)
    bool_param(node, 'transient', True,
                 'on a change of load, speed or modification carry the state on (the '
                 'physical transient); false: restart at the new periodic state')
    float_param(node, 'tvms_torque_step_Nm', 0.0, 0.0, 1000.0,
                  'new TVMS curve only when the torque moved this much (0: always)')
    g = cfg.grating
    bool_param(node, 'grating_error', True, 'add the gratings\' systematic error')
    bool_param(node, 'grating_noise', True, 'add the gratings\' position noise')
    bool_param(node, 'grating_quantise', True, 'quantise to the interpolation step')
    float_param(node, 'grating_accuracy_arcsec', g.accuracy_arcsec, 0.0, 100.0,
                  '+- system accuracy of each grating (arcsec)')
    float_param(node, 'grating_noise_arcsec', g.noise_arcsec, 0.0, 10.0,
                  'position noise, 1 sigma (arcsec)')
    int_param(node, 'grating_lines', g.lines, 1, 10_000_000, 'lines per revolution')
    int_param(node, 'grating_interpolation', g.interpolation, 1, 1_000_000,
                'interpolation steps per signal period')
    int_param(node, 'grating_seed', g.seed, 0, 2**31 - 1, 'seed of the grating errors')
    int_param(node, 'batch_steps', 256, 1, 100_000, 'most steps per timer tick')
    float_param(node, 'real_time_factor', 0.0, 0.0, 1e9,
                  'simulated / wall time (0: as fast as the flow control allows)')
    float_param(node, 'duration_s', 0.0, 0.0, 1e9,
                  'stop after this simulated time (0: run until shut down)')
    int_param(node, 'status_every_mesh', 1, 1, 1_000_000,
                'mesh periods per /rig/dynamics/status message')
    bool_param(node, 'paused', False, 'hold the simulation (time stops)')
    float_param(node, 'hold_at_s', 0.0, 0.0, 1e9,
                  'hold when the simulated time reaches this (0: no hold); the optimizer '
                  'sets it to the end of a collection window')
    bool_param(node, 'publish_truth', True, 'publish /rig/truth and /rig/loa_accel')
    return cfg
