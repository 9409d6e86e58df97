# ROS 2 parameter file of the gear_twin graph (docs/ros-graph.md).
#
#   ros2 run gear_twin gear_dynamics --ros-args --params-file config/twin_params.yaml
#   gear-twin rig --scenario sweep            (uses this file; scenario values override)
#
# Every node runs on simulated time (/clock from gear_dynamics, or bag_player on replay).
# Only values that differ from the nodes' declared defaults, or that a rig engineer is
# likely to change, are listed; `ros2 param describe <node> <name>` shows every parameter
# with its range and description.

/**:
  ros__parameters:
    use_sim_time: true

gear_dynamics:
  ros__parameters:
    steps_per_mesh: 48            # integration steps per mesh cycle
    drive_source: topic           # follow /rig/drive from motor_torque
    batch_steps: 256              # steps per timer tick
    real_time_factor: 0.0         # 0: as fast as the flow control allows
    status_every_mesh: 1          # /rig/dynamics/status per mesh period
    grating_error: true           # RPN 886 systematic error (+-accuracy, harmonics 1..3)
    grating_noise: true
    flow_consumers: [recorder, lte_estimator]
    max_lag_steps: 1024

motor_torque:
  ros__parameters:
    publish_rate_hz: 100.0        # drive state rate (simulated time)
    torque_ramp_Nm_per_s: 0.0     # 0: step changes
    speed_ramp_rpm_per_s: 0.0

lte_estimator:
  ros__parameters:
    summary_period_s: 1.0         # /rig/lte/summary period (simulated time)
    publish_lte: true

optimizer:
  ros__parameters:
    settle_periods: 20            # least mesh periods before the periodic test
    settle_window: 3
    settle_tol: 1.0e-4
    collect_periods: 10           # mesh periods of the RMS
    lte_revolutions: 1.0          # gear revolutions of the LTE experiment

recorder:
  ros__parameters:
    flush_period_s: 1.0           # wall seconds: at most this much is lost on SIGKILL
    compression: zstd

bag_player:
  ros__parameters:
    use_sim_time: false           # the player is the clock
    rate: 1.0
    publish_clock: true
    flow_consumers: []
