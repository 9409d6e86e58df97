"""ROS 2 nodes of gear_twin: the only modules that import rclpy.

One module per node (``ros2 run gear_twin <node>``); rclpy loads with the first name used.

The public face of ``gear_twin.nodes``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``run_scenario``: the rig's graph in one process
- ``run_bridge_cases``: the DAQ bridge benchmark's graph side
- ``consumers_case``, ``chain_case``: the consumers' and the chain's benchmark graph side
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=None,
    submod_attrs={
        "rig": ["run_scenario"],
        "bench_bridge": ["run_bridge_cases"],
        "bench_consumers": ["consumers_case", "chain_case"],
    },
)
