"""Configuration: the schema (frozen dataclasses), the loader and its limits.

The one reader of config files and its typed, dotted-key one-line errors.

The public face of ``gear_twin.config``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``load_config``, ``config_with``, ``fit_loads_problem``, ``LEAD_SLOPE_MAX_UM``,
  ``MAX_CONDITIONS``, ``MAX_SPEED_RPM``, ``MAX_TORQUE_NM``, ``MIN_FIT_LOAD_NM``,
  ``SEED_RANGE``: defaults, merge, validation; the loader's ranges
- ``Config``, ``PairConfig``, ``MaterialConfig``, ``RackConfig``, ``DriveLineConfig``,
  ``FeConfig``, ``ComplianceOptions``, ``Scheme``: the frozen dataclasses
  (``ComplianceOptions``: the ``slice_compliance`` section; ``Scheme``: a named modification)
- ``with_section``: a config with one section's values changed, checked by that section's
  own rules (no YAML read again)
- ``TEETH_RANGE``: typed access and its ranges
- ``PATH_SHOWN_CHARS``: the safe YAML reader and how much of a path an error shows
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=None,
    submod_attrs={
        "loader": ["load_config", "config_with", "fit_loads_problem", "LEAD_SLOPE_MAX_UM",
                   "MAX_CONDITIONS", "MAX_SPEED_RPM", "MAX_TORQUE_NM", "MIN_FIT_LOAD_NM",
                   "SEED_RANGE"],
        "schema": ["Config", "PairConfig", "MaterialConfig", "RackConfig", "DriveLineConfig",
                   "FeConfig", "ComplianceOptions", "Scheme"],
        "variation": ["with_section"],
        "checks": ["TEETH_RANGE"],
        "yaml_safe": ["PATH_SHOWN_CHARS"],
    },
)
