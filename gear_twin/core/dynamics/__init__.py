"""Gear dynamics: the 12-DOF model (Eqs. 1-20), its periodic response, run-up and modes.

``modes`` is exported as the module (its function ``modes.modes`` has the module's name),
``harmonic_balance`` as the module (its switch ``harmonic_balance.REAL_FORM``).

The public face of ``gear_twin.core.dynamics``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``DynamicModel``, ``DOF_NAMES``, ``check_positive``: the bending-torsion-axial-swing
  model, its degree-of-freedom names, its positivity check
- ``TangentCurve``, ``require_secant``, ``synthetic_stiffness``: mesh stiffness curves over
  one mesh cycle
- ``decompose``: the share of X^2 and the amplification per mesh harmonic
- ``integrate_to_periodic``: the solve_ivp reference of the harmonic balance
- ``TimeStepper``: the exact-transition time stepper (the twin's plant)
- ``modes`` (module), ``modes_at_load``: natural frequencies, mode shapes, mesh
  strain-energy shares (``modes.modes``), and at a load
- ``run_up``, ``run_up_map``, ``speed_grid``: run-up: X and mesh-order amplitudes per speed
- ``DriveLineModel``: the pair with motor rotor, couplings, brake and PI
- ``DriveLineStepper``: its fixed-step Magnus stepper
- ``harmonic_balance`` (module): the periodic steady state's (2N+1) solve
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["modes", "harmonic_balance"],
    submod_attrs={
        "model": ["DynamicModel", "DOF_NAMES", "check_positive"],
        "stiffness": ["TangentCurve", "require_secant", "synthetic_stiffness"],
        "decomposition": ["decompose"],
        "transient": ["integrate_to_periodic"],
        "stepper": ["TimeStepper"],
        "modes": ["modes_at_load"],
        "runup": ["run_up", "run_up_map", "speed_grid"],
        "driveline": ["DriveLineModel"],
        "driveline_stepper": ["DriveLineStepper"],
    },
)
