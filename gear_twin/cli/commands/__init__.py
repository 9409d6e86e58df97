"""Sub-commands of ``gear-twin``: one module each with HELP, add_arguments(p), run(args).

Each command imports the core it runs inside ``run``.

The public face of ``gear_twin.cli.commands``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``geometry`` (module): ``gear-twin geometry``
- ``tca`` (module): ``gear-twin tca``
- ``ltca`` (module): ``gear-twin ltca``
- ``tvms`` (module): ``gear-twin tvms``
- ``dynamics`` (module): ``gear-twin dynamics``
- ``optimize`` (module): ``gear-twin optimize``
- ``schemes`` (module): ``gear-twin schemes``
- ``uncertainty`` (module): ``gear-twin uncertainty``
- ``bench`` (module): ``gear-twin bench``
- ``rig`` (module): ``gear-twin rig``
- ``import_csv`` (module): ``gear-twin import-csv``
- ``export_csv`` (module): ``gear-twin export-csv``
- ``analyze`` (module): ``gear-twin analyze``
- ``compare`` (module): ``gear-twin compare``
- ``report`` (module): ``gear-twin report``
- ``demo`` (module): ``gear-twin demo``
- ``modes`` (module): ``gear-twin modes``
- ``run_up`` (module): ``gear-twin run-up``
- ``duty_cycle`` (module): ``gear-twin duty-cycle``
- ``fe_compliance`` (module): ``gear-twin fe-compliance``
- ``sheet`` (module): ``gear-twin sheet``
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["geometry", "tca", "ltca", "tvms", "dynamics", "optimize", "schemes", "uncertainty", "bench", "rig", "import_csv", "export_csv", "analyze", "compare", "report", "demo", "modes", "run_up", "duty_cycle", "fe_compliance", "sheet"],
    submod_attrs={
    },
)
