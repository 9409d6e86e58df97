"""Pipelines chaining the core, the twin, the analysis and the report (``gear-twin demo``).

The demo's ROS part is in ``twin``.

The public face of ``gear_twin.pipeline``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``run_demo``: the main job end to end
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=None,
    submod_attrs={
        "demo": ["run_demo"],
    },
)
