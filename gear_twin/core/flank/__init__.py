"""The flank: modification (a, b), the generated surface, its deviation and the unloaded TCA.

``physical`` is also exported as the module (its switch ``physical.TABLE_GUESS``).

The public face of ``gear_twin.core.flank``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``Modification``, ``PhysicalModification``, ``MAX_LEAD_SLOPE``: the modification (a, b),
  its physical amounts (tip, crown, root), the lead slope limit
- ``check_coefficients``: the one admissibility check of (a, b) on a pair (CLI, config,
  node)
- ``physical`` (module), ``to_physical``, ``from_physical``, ``max_b``: (a, b) <-> physical
  amounts on the generated flank, the largest admissible b
- ``DeviationModel``, ``a_limit``, ``transverse_section``: the fast exact deviation map from
  the involute helicoid, the largest admissible a
- ``deviation_full``: the generated pinion flank by the meshing equation (Eqs. 27-33)
- ``run_tca``, ``gap_field``, ``GapField``: unloaded TCA: geometric TE, contact path, gap
  field
- ``pinion_tolerances``, ``profile_evaluation_range``, ``lead_evaluation_range``: ISO 1328-1
  tolerances and evaluation ranges
- ``FlankSheet``, ``flank_sheet``, ``diameter_of_roll``, ``topography_grid``: the flank
  sheet: profile and lead traces, topography
- ``Topography``, ``from_charts``: a measured flank topography
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["physical"],
    submod_attrs={
        "modification": ["Modification", "PhysicalModification", "MAX_LEAD_SLOPE"],
        "limits": ["check_coefficients"],
        "physical": ["to_physical", "from_physical", "max_b"],
        "deviation": ["DeviationModel", "a_limit", "transverse_section"],
        "surfaces": ["deviation_full"],
        "tca": ["run_tca", "gap_field", "GapField"],
        "iso1328": ["pinion_tolerances", "profile_evaluation_range", "lead_evaluation_range"],
        "sheet": ["FlankSheet", "flank_sheet", "diameter_of_roll", "topography_grid"],
        "topography": ["Topography", "from_charts"],
    },
)
