"""Pipelines chaining the core, the twin, the analysis and the report (``gear-twin demo``)."""
