"""Finite-element tooth compliance: a 3D segment of each gear (gmsh + scikit-fem).

``mesh`` builds the twisted multi-tooth segment, ``elasticity`` assembles and factorises
quadratic-tetrahedron linear elasticity, ``influence`` turns unit loads on the flank into
the normal-direction influence coefficients of the contact cells, ``cache`` keeps them on
disk keyed by a hash. The method and its validation are in docs/fe-compliance.md.

The public face of ``gear_twin.core.contact.fe``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``fe_compliance``, ``gear_influence``, ``cache_status``, ``clear_memory``: the FE
  compliance of a pair (cells, memo, on-disk cache), one gear's influence matrix, the
  cache's state, the in-memory memo cleared
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=None,
    submod_attrs={
        "build": ["fe_compliance", "gear_influence", "cache_status", "clear_memory"],
    },
)
