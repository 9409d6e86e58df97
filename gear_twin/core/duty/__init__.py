"""Duty cycle: a vehicle speed trace -> pinion torque x speed histogram -> Eq. 34 weights.

:mod:`.trace` reads a speed trace (the shipped WLTC class 3b table or any CSV),
:mod:`.vehicle` turns it into the motor (pinion) torque and speed at every sample (road
load + inertia, motor limits), :mod:`.histogram` bins the drive time over torque x speed
and gives the working conditions and weights of the objective (Eq. 34).

The public face of ``gear_twin.core.duty``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``load_trace``: a speed trace (WLTC class 3b or a CSV)
- ``OperatingPoints``, ``operating_points``, ``LIMIT_REL_TOL``: pinion torque and speed per
  sample, and the tolerance of the motor limits
- ``DutyMap``, ``duty_map``: the torque x speed map and its weights
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=None,
    submod_attrs={
        "trace": ["load_trace"],
        "vehicle": ["OperatingPoints", "operating_points", "LIMIT_REL_TOL"],
        "histogram": ["DutyMap", "duty_map"],
    },
)
