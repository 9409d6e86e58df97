"""The HTML report (and its figures) on one GearPair.

matplotlib loads only when a figure is drawn.

The public face of ``gear_twin.report``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``build_report``, ``POOL_WORKERS``: the report's builder and its process-pool size
- ``save_figure``: a figure saved as PNG
- ``modes_figure``, ``runup_figure``, ``campbell_figure``, ``duty_histogram_figure``,
  ``x_heatmap_figure``: modes, run-up, Campbell and duty heat maps
- ``write_sheet``: the flank sheet's files
- ``SCHEMES_JSON``, ``read_schemes_json``, ``write_schemes_json``: the schemes' results
  saved for a later report
- ``sections`` (module): one module per report section (sub-package)
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["sections"],
    submod_attrs={
        "builder": ["build_report", "POOL_WORKERS"],
        "figures": ["save_figure"],
        "map_figures": ["modes_figure", "runup_figure", "campbell_figure", "duty_histogram_figure",
                        "x_heatmap_figure"],
        "flank_sheet": ["write_sheet"],
        "saved": ["SCHEMES_JSON", "read_schemes_json", "write_schemes_json"],
    },
)
