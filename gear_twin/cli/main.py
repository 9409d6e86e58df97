"""The ``gear-twin`` command line: a thin dispatcher over :mod:`gear_twin.cli.commands`.

Each sub-command lives in ``gear_twin/cli/commands/<name>.py`` (dashes in the command name
become underscores) and provides ``HELP``, ``add_arguments(parser)`` and
``run(args) -> int``; :data:`COMMANDS` lists the names. The command modules import the
core (numpy, scipy), rclpy, pymoo and matplotlib inside ``run``, where they use them, so
``gear-twin --help`` and ``gear-twin <command> --help`` load none of them (about 0.3 s of
CPU) and ``gear-twin geometry`` never pays for rclpy. A dependency missing (another
interpreter than the project's venv) is one line saying to use the venv.

User errors (:class:`gear_twin.errors.GearTwinError`) are printed as one line on stderr,
exit status 2; never a traceback. A quantity the core names in an error is replaced by the
command's option for it (:func:`gear_twin.cli.options.as_option_error`). The same one line
for a result that cannot be written (:func:`write_stdout`: a full disk, a closed stdout;
``| head`` ends quietly, exit 0), any other OSError, a MemoryError, and a result holding
NaN / inf (``emit(..., finite=...)``). Python warnings raised while a command runs are
shown after it succeeds and dropped when it fails (its error is its one line).
"""
from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import re
import sys
import warnings
from typing import Any
from collections.abc import Sequence

from gear_twin.cli.checks import require_finite
from gear_twin.cli.options import as_option_error, quantity_options
from gear_twin.config import PATH_SHOWN_CHARS
from gear_twin.errors import GearTwinError, short_repr

#: the sub-commands in the order ``gear-twin --help`` lists them; each module's ``HELP`` is
#: its one-line help
COMMANDS = ("geometry", "tca", "ltca", "tvms", "dynamics", "optimize", "schemes",
            "uncertainty", "bench", "rig", "import-csv", "export-csv", "analyze", "compare",
            "report", "demo", "modes", "run-up", "duty-cycle", "fe-compliance", "sheet")


def _module_name(command: str) -> str:
    return "gear_twin.cli.commands." + command.replace("-", "_")


def _finite(obj: Any) -> Any:
    """Replace NaN/inf by None so that the JSON output is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return _finite(obj.tolist())
    return obj


def write_stdout(text: str) -> None:
    """Write ``text`` to stdout and flush: the one writer of results. A closed stdout or a
    failed write (a full disk: ``> /dev/full``) is a GearTwinError (one line, exit 2); a
    reader that went away (``| head``) stays BrokenPipeError (exit 0, :func:`main`)."""
    if sys.stdout is None:
        raise GearTwinError("standard output is closed: nowhere to write the result")
    try:
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except (OSError, ValueError) as exc:   # ValueError: "I/O operation on closed file"
        why = getattr(exc, "strerror", None) or str(exc)
        raise GearTwinError(f"cannot write the result to standard output: {why}") from None


def emit(args: argparse.Namespace, data: dict, table: str | None = None,
         finite: str | None = None) -> None:
    """Print ``data`` as JSON (``--json``) or ``table`` (a readable text) on stdout
    (built whole first, then written once by :func:`write_stdout`). ``finite``: the
    inputs of a computed result (``--torque 250 --speed-rpm 5000``); a NaN or inf in
    ``data`` is then refused naming them (:func:`gear_twin.cli.checks.require_finite`)
    instead of printed."""
    if finite is not None:
        require_finite(data, finite)
    if getattr(args, "json", False) or table is None:
        text = json.dumps(_finite(data), indent=2, allow_nan=False) + "\n"
    else:
        text = table.rstrip("\n") + "\n"
    write_stdout(text)


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null so that the interpreter's flush at exit cannot fail again
    (and print "Exception ignored ..."): what is still buffered goes nowhere."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.close(fd)
    except OSError:
        pass


def _error(message: str) -> None:
    """The one error line on stderr (nothing if stderr is closed or cannot be written)."""
    try:
        if sys.stderr is not None:
            sys.stderr.write(f"gear-twin: error: {message}\n")
            sys.stderr.flush()
    except (OSError, ValueError):
        pass


#: what argparse takes as a (negative) value: "-" then a number, lists and ranges of them
_NEGATIVE_VALUE = re.compile(r"^-\.?\d[\d.eE+\-,:]*$")


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad options as our one-line error with exit status 2, and
    takes a value that starts like a negative number (``--loads -5,5``, ``-1e3``,
    ``-5:5:1``) as a value, not as an unknown option."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_VALUE

    def error(self, message: str) -> None:
        self.exit(2, f"gear-twin: error: {message}\n")

    def _print_message(self, message: str, file=None) -> None:
        # argparse swallows a failed write (--help > /dev/full said nothing, exit 0): let
        # the OSError reach main(), which reports it in one line, exit 2
        file = file if file is not None else sys.stderr
        if message and file is not None:
            file.write(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gear-twin", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        module = importlib.import_module(_module_name(name))
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        p.add_argument("--config", metavar="FILE", default=None,
                       help="gear pair / rig config (YAML); default: the embedded "
                            "config/bev_input_stage.yaml")
        p.add_argument("--json", action="store_true", help="machine-readable JSON output")
        module.add_arguments(p)
        p.set_defaults(_run=module.run,
                       _own_options=getattr(module, "QUANTITY_OPTIONS", {}))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gear-twin``; returns the process exit status."""
    try:
        return _main(argv)
    except BrokenPipeError:
        # the reader of stdout went away (e.g. `| head`): not an error of ours
        _silence_stdout()
        return 0
    except OSError as exc:   # stdout / stderr on a full disk (--help > /dev/full) ...
        _silence_stdout()
        _error(f"cannot write the output: {exc.strerror or type(exc).__name__}")
        return 2


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # --help: its text must reach stdout, or say why not
        if exc.code in (0, None) and sys.stdout is not None:
            sys.stdout.flush()   # OSError (a full disk) -> main: one line, exit 2
        raise
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        if sys.stdout is None:   # `gear-twin geometry >&-`: refuse before any work
            raise GearTwinError("standard output is closed: nowhere to write the result "
                                "(redirect it, e.g. > /dev/null)")
        with warnings.catch_warnings(record=True) as caught:
            status = int(args._run(args) or 0)
        for w in caught:   # a success shows its warnings; an error is its one line only
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        return status
    except GearTwinError as exc:   # the core names quantities: say the option
        names = {**quantity_options(args), **args._own_options}
        _silence_stdout_if_failed()
        _error(str(as_option_error(exc, names)))
        return 2
    except OSError as exc:   # a file of ours that cannot be written or read: one line
        if isinstance(exc, BrokenPipeError):
            raise
        name = f" {short_repr(exc.filename, PATH_SHOWN_CHARS)}" if exc.filename else ""
        _error(f"cannot access{name}: {exc.strerror or type(exc).__name__}")
        return 2
    except ModuleNotFoundError as exc:   # another interpreter than the project's venv
        if (exc.name or "gear_twin").split(".")[0] == "gear_twin":
            raise
        _error(f"No module named {exc.name!r}: run gear-twin from the project's venv "
               f"(`make setup`, then `.venv/bin/gear-twin`)")
        return 2
    except MemoryError as exc:   # an allocation nothing sized beforehand: one line
        _error(f"out of memory: {str(exc) or 'an allocation failed'}; use smaller sizes")
        return 2
    except KeyboardInterrupt:
        try:
            if sys.stderr is not None:
                sys.stderr.write("gear-twin: interrupted\n")
        except (OSError, ValueError):
            pass
        return 130


def _silence_stdout_if_failed() -> None:
    """After a failed write to stdout, what is still buffered must not be flushed at exit."""
    out = sys.stdout
    if out is None:
        return
    try:
        out.flush()
    except (OSError, ValueError):
        _silence_stdout()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
