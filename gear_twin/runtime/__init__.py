"""Process plumbing without ROS: discovery default, resources, threads, files, progress.

``progress`` and ``jitcache`` are exported as modules (``progress.progress`` has its
module's name).

The public face of ``gear_twin.runtime``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``ensure_localhost_discovery``, ``DEFAULT_DISCOVERY_RANGE``, ``DISCOVERY_RANGE_VAR``: DDS
  discovery on the local host unless set
- ``config_path``: the embedded config files
- ``BlasThreads``: BLAS thread limits
- ``DOMAIN_VAR``, ``claim_domain``, ``parse_domain_id``: the DDS domain a rig run claims
- ``require_memory``: an estimate checked before a large allocation
- ``atomic_write``, ``load_json``, ``read_capped``, ``seal``, ``unseal``,
  ``user_cache_root``, ``disk_full_message``, ``CACHE_VAR``: exclusive temporaries, atomic
  rename, capped reads, sealed caches
- ``progress`` (module): progress lines on stderr
- ``jitcache`` (module): numba's cache in the private folder
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["progress", "jitcache"],
    submod_attrs={
        "rosenv": ["ensure_localhost_discovery", "DEFAULT_DISCOVERY_RANGE", "DISCOVERY_RANGE_VAR"],
        "resources": ["config_path"],
        "blas": ["BlasThreads"],
        "domain": ["DOMAIN_VAR", "claim_domain", "parse_domain_id"],
        "memory": ["require_memory"],
        "securefile": ["atomic_write", "load_json", "read_capped", "seal", "unseal",
                       "user_cache_root", "disk_full_message", "CACHE_VAR"],
    },
)
