"""The science core: geometry, flank, contact, dynamics, optimisation, LTE, duty cycle, rig.

Never imports rclpy. The sub-packages have their own faces; this one gives the pair
every model starts from and the sub-packages themselves.

The public face of ``gear_twin.core``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``GearGeometry``: the pair's derived quantities (Table 2 -> base radii, contact ratios,
  ISO 6336-1 stiffness)
- ``pair`` (module), ``GearPair``: config + geometry + the one compliance / gaps / LTCA / TVMS
  cache (the module holds its switches, e.g. ``LEAN_FIT``)
- ``checked``, ``check_scheme``: what the models cannot compute, refused (a loaded config
  admitted, a named scheme checked on the pair)
- ``slice_calibration`` (module), ``calibrate``, ``tvms_harmonics``: the least-squares fit
  of the slice compliance to the FE TVMS (the module also holds its fit ``LOADS``)
- ``contact`` (module): loaded tooth contact (sub-package)
- ``duty`` (module): duty cycle: speed trace -> torque x speed histogram (sub-package)
- ``dynamics`` (module): the 12-DOF model, harmonic balance, run-up, modes, shafts
  (sub-package)
- ``flank`` (module): flank modification, generated surfaces, unloaded TCA (sub-package)
- ``lte`` (module): Eq. 36 and the LTE summaries (sub-package)
- ``optimize`` (module): Eq. 34, the evaluators, the GA and the studies around it
  (sub-package)
- ``rig`` (module): the test rig without ROS: plants, drive, experiment plans (sub-package)
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["slice_calibration", "contact", "duty", "dynamics", "flank", "lte", "optimize",
                "pair", "rig"],
    submod_attrs={
        "geometry": ["GearGeometry"],
        "pair": ["GearPair"],
        "admissible": ["checked", "check_scheme"],
        "slice_calibration": ["calibrate", "tvms_harmonics"],
    },
)
