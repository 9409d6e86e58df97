"""Analysis of recorded bags: LTE per operating point, measured vs simulated, run-up orders.

``compare`` is exported as the module too (the report's section reads it).

The public face of ``gear_twin.analysis``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``analyze_bag``: a bag's LTE per operating-point segment
- ``compare`` (module), ``compare_bags``, ``plot_compare``, ``plot_analysis``,
  ``without_curves``: measured vs simulated LTE and their figures
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["compare"],
    submod_attrs={
        "analyze": ["analyze_bag"],
        "compare": ["compare_bags", "plot_compare", "plot_analysis", "without_curves"],
    },
)
