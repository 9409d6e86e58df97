"""Benchmarks of the science core: each module has ``run(repeats: int) -> dict``.

``gear-twin bench`` runs them.

The public face of ``gear_twin.benchmarks``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``ltca`` (module): the contact solver and the robust objective per candidate
- ``grid_study`` (module): the grid cost table and the reference / fast candidate pair
- ``verification`` (module): the fine-grid / FE re-ranking
- ``dynamics`` (module): harmonic balance, stepper, run-up, modes, duty cycle, GA
- ``shafts`` (module): the shaft-bearing model
- ``surfaces`` (module): generated flank and unloaded TCA
- ``bag_io`` (module): bag writing and reading
- ``fe`` (module): the FE compliance
- ``rig`` (module): the rig graph
- ``rig_bridge`` (module): the DAQ bridge
- ``rig_consumers`` (module): estimator + recorder per sample vs per block
- ``rig_chain`` (module): the DAQ -> bridge -> estimator + recorder chain
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["ltca", "grid_study", "verification", "dynamics", "shafts", "surfaces", "bag_io", "fe", "rig", "rig_bridge", "rig_consumers", "rig_chain"],
    submod_attrs={
    },
)
