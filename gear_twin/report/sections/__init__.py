"""The report's sections, one module each, in the order the builder runs them.

Each module has the section's title and a function of the builder.

The public face of ``gear_twin.report.sections``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``geometry`` (module): the pair's geometry
- ``tca`` (module): unloaded TCA
- ``tvms`` (module): TVMS curves
- ``lte`` (module): LTE curves
- ``ptp_vs_load`` (module): LTE peak-to-peak over load
- ``schemes`` (module): Table 3 analogue
- ``table4`` (module): Table 4 analogue
- ``accel`` (module): vibration acceleration along the LOA
- ``decomposition`` (module): the share of X^2 per mesh harmonic
- ``objective_map`` (module): the objective over (tip relief, crown)
- ``pareto`` (module): the Pareto front
- ``misalignment`` (module): misalignment and K_Hbeta
- ``modes`` (module): natural modes
- ``run_up`` (module): run-up and Campbell diagram
- ``duty_cycle`` (module): duty cycle
- ``flank_sheet`` (module): the flank sheet
- ``uncertainty`` (module): the uncertainty of the answer
- ``measured_vs_simulated`` (module): measured vs simulated LTE
- ``twin_recordings`` (module): the twin's recordings
- ``plot_twin_sweep``: the twin sweep's figure
- ``write_tornado``: the uncertainty tornado figure (also ``gear-twin uncertainty --plot``)
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["geometry", "tca", "tvms", "lte", "ptp_vs_load", "schemes", "table4", "accel", "decomposition", "objective_map", "pareto", "misalignment", "modes", "run_up", "duty_cycle", "flank_sheet", "uncertainty", "measured_vs_simulated", "twin_recordings"],
    submod_attrs={
        "twin_recordings": ["plot_twin_sweep"],
        "uncertainty": ["write_tornado"],
    },
)
