"""The test rig without ROS: plants, drive programme, experiment plans and their results.

What the nodes run, testable without rclpy.

The public face of ``gear_twin.core.rig``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``DynamicsPlant``, ``ModelSettings``, ``PeriodStatus``, ``MIN_SPEED_RPM``,
  ``MIN_TORQUE_NM``: what gear_dynamics does, and its operating limits
- ``DriveLinePlant``, ``RUNUP_CHANNELS``: the run-up's plant (blocks of samples)
- ``DriveProgram``: the motor-torque node's drive programme
- ``ExperimentPlan``, ``Step``, ``GaSettings``, ``check_settings``, ``ga_summary``,
  ``MODES``, ``LOAD_RANGE_NM``, ``SPEED_RANGE_RPM``, ``REL_TOL``: sweep, LTE and GA plans,
  their settings and ranges
- ``run_step``, ``ConductSettings``, ``StepFailed``, ``Announce``, ``SetParameters``,
  ``NextPeriod``, ``HeldAt``, ``EstimatorAt``, ``ResetEstimator``, ``SummarizeEstimator``,
  ``DYNAMICS``: one step's procedure (settle, hold, collect, retry) as requests
- ``StepRow``, ``ExperimentTable``: step rows and the experiment table
- ``ScenarioResult``, ``check_network_env``, ``ltca_reference``, ``merge_overrides``,
  ``row_line``, ``rows_table``, ``scenario_parameters``: the ``gear-twin rig`` scenarios
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=None,
    submod_attrs={
        "plant": ["DynamicsPlant", "ModelSettings", "PeriodStatus", "MIN_SPEED_RPM",
                  "MIN_TORQUE_NM"],
        "driveline_plant": ["DriveLinePlant", "RUNUP_CHANNELS"],
        "drive": ["DriveProgram"],
        "experiment": ["ExperimentPlan", "Step", "GaSettings", "check_settings", "ga_summary",
                       "MODES", "LOAD_RANGE_NM", "SPEED_RANGE_RPM", "REL_TOL"],
        "conductor": ["run_step", "ConductSettings", "StepFailed", "Announce", "SetParameters",
                      "NextPeriod", "HeldAt", "EstimatorAt", "ResetEstimator",
                      "SummarizeEstimator", "DYNAMICS"],
        "results": ["StepRow", "ExperimentTable"],
        "scenario": ["ScenarioResult", "check_network_env", "ltca_reference", "merge_overrides",
                     "row_line", "rows_table", "scenario_parameters"],
    },
)
