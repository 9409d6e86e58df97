"""The one line an example prints when it runs outside the project's venv.

The examples need the project's dependencies (numpy, mcap, rclpy ...), which ``make
setup`` installs into ``.venv``; run with another interpreter they would end in a
traceback ("No module named 'mcap'"). Each example imports them inside
``try: ... except ModuleNotFoundError`` and, when run as a script, calls
:func:`exit_missing`: one line saying how to run it, exit status 2.

>>> exit_missing(ModuleNotFoundError("No module named 'mcap'", name="mcap"), "custom_sweep")
Traceback (most recent call last):
...
SystemExit: 2
"""
from __future__ import annotations

import sys
from typing import NoReturn


def hint(missing: str, example: str) -> str:
    """The line: what is missing and the commands that run ``example`` with the venv."""
    return (f"{example}: error: No module named {missing!r}: run the examples with the "
            f"project's venv: `make setup`, then `scripts/in-loopback-netns "
            f".venv/bin/python -m gear_twin.examples.{example} ...`")


def exit_missing(exc: ModuleNotFoundError, example: str) -> NoReturn:
    """Print :func:`hint` for ``exc`` on stderr and exit with status 2."""
    sys.stderr.write(hint(exc.name or str(exc), example) + "\n")
    raise SystemExit(2)
