"""Process plumbing without ROS: discovery default, resources, threads, files, progress.

The public face of ``gear_twin.runtime``: its names are its modules, each imported on
first use by the import system (``from gear_twin.runtime import progress``). This face
imports nothing, not even ``lazy_loader``: ``import gear_twin`` loads it (the discovery
default), and that must work with the standard library alone, so that an example run
outside the project's venv can still say how to run it (``examples/venv_hint.py``).

- ``rosenv`` (module): DDS discovery on the local host unless set
  (``ensure_localhost_discovery``)
- ``resources`` (module): the embedded config files (``config_path``)
- ``blas`` (module): BLAS thread limits (``BlasThreads``)
- ``domain`` (module): the DDS domain a rig run claims
- ``memory`` (module): an estimate checked before a large allocation (``require_memory``)
- ``securefile`` (module): exclusive temporaries, atomic rename, capped reads, sealed caches
- ``progress`` (module): progress lines on stderr (``progress.progress``)
- ``jitcache`` (module): numba's cache in the private folder
"""
__all__ = ["blas", "domain", "jitcache", "memory", "progress", "resources", "rosenv",
           "securefile"]
