"""The command line, ``gear-twin``: the dispatcher, the option parsers, one module per command.

Importing it loads no core: ``gear-twin --help`` stays light (test/test_front_door.py).

The public face of ``gear_twin.cli``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``main`` (module): the dispatcher (``main``, ``emit``, one-line errors, the one stdout
  writer)
- ``options`` (module): the option parsers (modification, operating conditions, GA, lists)
- ``checks`` (module): size bounds, finite results, ``--plot`` paths
- ``commands`` (module): one module per sub-command (sub-package)
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["main", "options", "checks", "commands"],
    submod_attrs={
    },
)
