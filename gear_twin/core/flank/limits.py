"""The (a, b) a flank of this pair admits: THE one check of a modification's coefficients
against the geometry (the command line's ``--a`` / ``--b``, the ``gear_dynamics`` node's
``modification_a`` / ``modification_b`` and a config's ``schemes[i].a`` / ``.b`` all call
:func:`check_coefficients` and name their own option, parameter or key with
:meth:`~gear_twin.errors.GearTwinError.renamed`).

* a finite in [0, A_MAX] and b finite and >= 0 (:func:`~gear_twin.core.flank.modification.
  check_modification`);
* a at most the undercut limit of the parabolic rack on this pinion
  (:func:`gear_twin.core.flank.deviation.a_limit`);
* b at most Eq. 31's real-root limit on this face, and at most the b that gives 2 mm of
  crown (:func:`gear_twin.core.flank.physical.max_b`).

>>> from gear_twin.config.loader import load_config
>>> from gear_twin.core.geometry import GearGeometry
>>> cfg = load_config()
>>> geo = GearGeometry.from_config(cfg)
>>> check_coefficients(geo, cfg.modification, 0.01048, 0.00184)   # Table 3, scheme 1
>>> try:
...     check_coefficients(geo, cfg.modification, 0.0, 10.0)
... except GearTwinError as exc:
...     print(exc.key, exc.value, exc.unit)
b 10.0 1/cm
"""
from __future__ import annotations

from gear_twin.core.flank.deviation import a_limit
from gear_twin.core.flank.modification import Modification
from gear_twin.core.flank.physical import max_b
from gear_twin.errors import GearTwinError


def check_coefficients(geo, mcfg, a: float, b: float) -> None:
    """GearTwinError with ``key`` ``"a"`` or ``"b"`` (``value`` the coefficient, ``unit``
    1/mm or 1/axial unit) unless this geometry admits the profile coefficient ``a`` and
    the axial coefficient ``b`` (``mcfg``: the config's ``modification`` section)."""
    Modification(a, b)   # a number, finite, in range (check_modification)
    unit = mcfg.axial_length_unit
    if a > 0:
        a_max = a_limit(geo)
        if a > a_max:
            raise GearTwinError(f"the parabolic rack undercuts the active profile of this "
                                f"pinion above a = {a_max:.4g} (1/mm)", key="a", value=a,
                                shown=f"{a:g}", unit="1/mm")
    if b > 0:
        b_max = max_b(geo, mcfg)
        if b > b_max:
            raise GearTwinError(f"this geometry admits b <= {b_max:.4g} (1/{unit}; beyond, "
                                f"Eq. 31 has no real root on this face or the crown exceeds "
                                f"2 mm)", key="b", value=b, shown=f"{b:g}", unit=f"1/{unit}")
