"""Loaded transmission error from the two gratings: Eq. 36, per-cycle peak-to-peak, orders.

One implementation each, shared by the lte_estimator node and ``gear-twin analyze``.

The public face of ``gear_twin.core.lte``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``lte_from_angles``, ``lte_from_gratings``: Eq. 36: LTE from the two grating angles
- ``pinion_order_spectrum``, ``synchronous_average``: order spectrum and synchronous average
- ``gap_free_runs``: the gap-free runs of a record
- ``analyze_lte``: a whole record through the same functions
- ``LteEstimator``: the streaming estimator (per sample and per block)
- ``JointResolver``: which joint of a JointState is which grating
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=None,
    submod_attrs={
        "angles": ["lte_from_angles", "lte_from_gratings"],
        "orders": ["pinion_order_spectrum", "synchronous_average"],
        "summary": ["gap_free_runs"],
        "window": ["analyze_lte"],
        "estimator": ["LteEstimator"],
        "joints": ["JointResolver"],
    },
)
