"""Bags: rosbag2 / MCAP writing, reading, recovery and the contract a bag must carry.

``recover`` is exported as the module (its function ``recover.recover`` has its name).

The public face of ``gear_twin.io.bag``. Every name loads lazily on first use (PEP 562
module ``__getattr__`` through ``lazy_loader.attach``): importing the face imports none of
its modules.

- ``BagWriter``, ``BagWriteError``, ``PARTIAL_KEY``: the bag writer (mcap library or the
  lean stream writer)
- ``read_bag``, ``open_reader``, ``bag_info``: reading a bag
- ``read_bag_data``, ``custom_data``, ``BagData``, ``Drive``, ``Gratings``, ``Series``,
  ``StatusMessage``, ``TEETH_KEY``: what a bag must carry, read as one record
- ``serialize``, ``joint_state``, ``qos_profile``, ``seconds_to_ns``, ``stamp_ns_from_cdr``:
  message construction and CDR stamps
- ``preflight``, ``check_file_output``, ``write_atomically``: the output lock and what
  ``--force`` may delete
- ``recover`` (module), ``unfinished_state``: recovery of an unfinished bag
- ``read_grating_blocks``: the grating blocks of a bag as one record
- ``bulk_items``, ``write_log``: a whole log written at once
- ``clock_payloads``, ``joint_state_payloads``: vectorised CDR encoding
- ``MISSING_KEY``, ``SENT_KEY``, ``Announcements``, ``missing``, ``missing_line``,
  ``status_name_from_cdr``: the publishers' sent counts against the bag's (a shortfall named)
"""
import lazy_loader as _lazy

__getattr__, __dir__, __all__ = _lazy.attach(
    __name__,
    submodules=["recover"],
    submod_attrs={
        "writer": ["BagWriter", "BagWriteError", "PARTIAL_KEY"],
        "reader": ["read_bag", "open_reader", "bag_info"],
        "contract": ["read_bag_data", "custom_data", "BagData", "Drive", "Gratings", "Series",
                     "StatusMessage", "TEETH_KEY"],
        "messages": ["serialize", "joint_state", "qos_profile", "seconds_to_ns",
                     "stamp_ns_from_cdr"],
        "ownership": ["preflight", "check_file_output", "write_atomically"],
        "recover": ["unfinished_state"],
        "blocks": ["read_grating_blocks"],
        "bulk": ["bulk_items", "write_log"],
        "cdr_encode": ["clock_payloads", "joint_state_payloads"],
        "sent_counts": ["MISSING_KEY", "SENT_KEY", "Announcements", "missing", "missing_line",
                        "status_name_from_cdr"],
    },
)
