"""Example scripts that use gear_twin's public API (run them with ``python -m``)."""
