"""Example scripts that use gear_twin's public API (run them with ``python -m``).

Run them with the project's venv: ``.venv/bin/python -m gear_twin.examples.<name>``.

The public face of ``gear_twin.examples``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``custom_sweep`` (module): a sweep launched from a Python script
- ``fake_daq`` (module): a stand-in rig DAQ for grating_bridge
- ``venv_hint`` (module): the one line an example prints outside the project's venv
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["custom_sweep", "fake_daq", "venv_hint"],
    submod_attrs={
    },
)
