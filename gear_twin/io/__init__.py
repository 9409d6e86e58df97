"""Data in and out: the ROS topic contract, measured logs (CSV, DAQ streams), bags.

``topics`` is exported as the module too (the topic names as one namespace).

The public face of ``gear_twin.io``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``topics`` (module), ``GRATINGS``, ``GRATING_NAMES``, ``TOPIC_TYPES``, ``DRIVE``,
  ``LOA_ACCEL``, ``OPTIMIZER_STATUS``, ``RECORDED_TOPICS``, ``RUNUP``: topic names, types
  and joint names: the ROS contract
- ``read_csv``, ``with_teeth``: measured grating logs (CSV) -> arrays with unit columns
- ``write_bag``, ``export_csv``: arrays -> a rosbag2 bag; a bag -> CSV
- ``read_relief_csv``, ``topography_from_table``, ``write_rows``: flank relief tables in and
  out
- ``adapt``, ``load_overrides``: rosbag2's QoS adaptation rule and its override files
- ``DaqLineParser``, ``DAQ_COLUMNS``: a rig DAQ's line stream
- ``Samples``, ``block_ranges``, ``NS_PER_S``: its gap-free segments and unwrapping
- ``DaqReceiver``, ``TRANSPORTS``: its TCP / UDP transport
- ``sample_block`` (module), ``MAX_BLOCK_SAMPLES``: the block convention of
  /rig/gratings/block
- ``bag`` (module): rosbag2 / MCAP reading and writing (sub-package)
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["topics", "sample_block", "bag"],
    submod_attrs={
        "topics": ["GRATINGS", "GRATING_NAMES", "TOPIC_TYPES", "DRIVE", "LOA_ACCEL",
                   "OPTIMIZER_STATUS", "RECORDED_TOPICS", "RUNUP"],
        "csv_import": ["read_csv", "with_teeth"],
        "measured_bag": ["write_bag", "export_csv"],
        "flank_csv": ["read_relief_csv", "topography_from_table", "write_rows"],
        "qos_policy": ["adapt", "load_overrides"],
        "daq_stream": ["DaqLineParser", "DAQ_COLUMNS"],
        "daq_segments": ["Samples", "block_ranges", "NS_PER_S"],
        "daq_transport": ["DaqReceiver", "TRANSPORTS"],
        "sample_block": ["MAX_BLOCK_SAMPLES"],
    },
)
