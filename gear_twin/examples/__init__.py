"""Example scripts that use gear_twin's public API (run them with ``python -m``).

Run them with the project's venv: ``.venv/bin/python -m gear_twin.examples.<name>``.

The public face of ``gear_twin.examples``: its names are its modules, each imported on
first use by the import system. This face imports nothing (not even ``lazy_loader``): an
example started outside the project's venv must get as far as its one-line hint.

- ``custom_sweep`` (module): a sweep launched from a Python script
- ``fake_daq`` (module): a stand-in rig DAQ for grating_bridge
- ``venv_hint`` (module): the one line an example prints outside the project's venv
"""
__all__ = ["custom_sweep", "fake_daq", "venv_hint"]
