"""Loaded tooth contact: compliance, the contact solver (LTCA), misalignment, TVMS fit.

The solver's switches (``ltca.SUBCELL``, ``contact_grid.LAYOUT``, ``compliance.clear_cache``)
are reached through the modules, which the face also exports.

The public face of ``gear_twin.core.contact``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``compliance`` (module), ``ToothCompliance``, ``build_compliance``, ``options_of``,
  ``foundation_hf``, ``foundation_is_psd``: tooth compliance (plate slices, Sainsot
  foundation, face and rim coupling) and its options (``options_of``; the options
  themselves are ``gear_twin.config.ComplianceOptions``)
- ``contact_grid`` (module), ``ContactGrid``: the cells of the contact lines per mesh
  position
- ``iso_khb_method_c``: ISO 6336-1 method C face load factor (comparison)
- ``ltca`` (module), ``LtcaResult``, ``solve_many``: the loaded TCA (semismooth Newton
  contact solver) over many torques; ``kernel_threads`` (module): its compiled kernel's
  chains on threads (``GEAR_TWIN_LTCA_THREADS``)
- ``Misalignment``, ``contact_pattern``, ``lead_gap``, ``misalignment_from_config``: lead
  slope deviations in the gaps, load distribution along the face, contact pattern
- ``sainsot_coefficients``: the Sainsot foundation's coefficients
- ``TvmsModel``, ``fit``, ``fit_error``: the three-load TVMS fit (Eqs. 21-23) and its error
- ``fe`` (module): finite-element tooth compliance (sub-package)
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["compliance", "contact_grid", "kernel_threads", "ltca", "fe"],
    submod_attrs={
        "compliance": ["ToothCompliance", "build_compliance", "options_of", "foundation_hf",
                       "foundation_is_psd"],
        "contact_grid": ["ContactGrid"],
        "iso_khb": ["iso_khb_method_c"],
        "ltca": ["LtcaResult", "solve_many"],
        "misalignment": ["Misalignment", "contact_pattern", "lead_gap", "misalignment_from_config"],
        "tooth_beam": ["sainsot_coefficients"],
        "tvms": ["TvmsModel", "fit", "fit_error"],
    },
)
