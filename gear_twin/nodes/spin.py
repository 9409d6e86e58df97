"""Process plumbing of the node mains: the executor choice (``GEAR_TWIN_EXECUTOR``),
SIGINT / SIGTERM handling that lets a run stop cleanly, and :func:`spin_main`, the one
``main()`` of every node (rclpy.init with a one-line error, spin, shutdown, exit code).
"""
from __future__ import annotations

import os
import signal
import sys
import tempfile
import threading
from typing import Any
from collections.abc import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

import gear_twin
from gear_twin.core.contact import kernel_threads
from gear_twin.errors import GearTwinError
from gear_twin.runtime.blas import BlasThreads
from gear_twin.runtime.domain import DOMAIN_VAR, parse_domain_id
from gear_twin.runtime.rosenv import ensure_localhost_discovery

# --------------------------------------------------------------------------- executors
#: environment variable choosing the executor of the node mains and the rig:
#: ``events`` (default: rclpy.experimental.EventsExecutor, about 6x the message rate of
#: the default executor in Python) or ``single`` (rclpy SingleThreadedExecutor)
EXECUTOR_VAR = 'GEAR_TWIN_EXECUTOR'


def make_executor(context=None):
    """The executor for gear_twin nodes (see :data:`EXECUTOR_VAR`)."""

    kind = os.environ.get(EXECUTOR_VAR, 'events').strip().lower()
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:  # an rclpy without the events executor
            pass
    return SingleThreadedExecutor(context=context)


class StopOnSignal:
    """SIGINT / SIGTERM during a run set :attr:`signal` instead of raising anywhere (a
    KeyboardInterrupt inside the bag writer could leave a chunk half written); the run
    loop then stops the graph and the recorder finalises the bag. Restored afterwards.
    Only in the main thread (elsewhere signals cannot be handled)."""

    def __init__(self) -> None:
        self.signal = ''
        self._old: dict[int, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame) -> None:
        del frame
        self.signal = signal.Signals(signum).name

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()


def init_quietly(init: Callable[[], None]) -> str:
    """Run ``init`` (rclpy.init) with the C-level stderr captured: on success the
    captured text is written out again; on failure it is returned, with the exception,
    as one line (rcl logs its own '[ERROR] ... Failed to parse' line first otherwise)."""

    sys.stderr.flush()
    with tempfile.TemporaryFile() as cap:
        saved = os.dup(2)
        os.dup2(cap.fileno(), 2)
        error = None
        try:
            init()
        except Exception as exc:
            error = exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        cap.seek(0)
        text = cap.read().decode(errors='replace')
    if error is None:
        if text:
            sys.stderr.write(text)
        return ''
    return ' '.join(f'{error}'.split())


def own_arguments(args=None) -> list[str]:
    """The command-line words before ``--ros-args`` (``args`` default: ``sys.argv[1:]``;
    a full argv, as rclpy takes it, starts with the program)."""
    words = list(sys.argv[1:] if args is None else args[1:] if args and
                 not str(args[0]).startswith('-') else args)
    return words[:words.index('--ros-args')] if '--ros-args' in words else words


def spin_main(node_class, args=None, *, prog: str) -> int:
    """The body of every node's ``main``: network default, init, spin, clean shutdown.

    Ends on SIGINT / SIGTERM (:class:`StopOnSignal`: a flag, never an exception in the
    middle of a callback), an external shutdown or KeyboardInterrupt; the node's
    ``close()`` (if any) runs before ``destroy_node``. A :class:`~gear_twin.errors.GearTwinError` while starting (a
    bad parameter value, a missing file) is printed as one line; exit status 2.
    ``--version`` (before ``--ros-args``) prints ``<prog> (gear_twin <version>)`` and
    exits 0 without starting ROS.
    """
    if '--version' in own_arguments(args):
        sys.stdout.write(f'{prog} (gear_twin {gear_twin.__version__})\n')
        return 0
    ensure_localhost_discovery()
    kernel_threads.one_thread_by_default()      # the graph's processes share the cores
    try:
        parse_domain_id(os.environ.get(DOMAIN_VAR))
    except GearTwinError as exc:
        sys.stderr.write(f'{prog}: error: {exc}\n')
        return 2
    failure = init_quietly(lambda: rclpy.init(args=args,
                                               signal_handler_options=SignalHandlerOptions.NO))
    if failure:               # rcl refused the command line (e.g. '-p name:=' empty)
        sys.stderr.write(f'{prog}: error: cannot start: {failure}\n')
        return 2
    stop = StopOnSignal()
    blas = BlasThreads()
    node = None
    status = 0
    try:
        node = node_class()
        executor = make_executor()
        executor.add_node(node)
        # spin_once in a loop rather than spin(): the loop sees a signal within 0.1 s
        while rclpy.ok() and not stop.signal and not getattr(node, 'exit_now', False):
            executor.spin_once(timeout_sec=0.1)
        drain = getattr(node, 'drain', None)
        if drain is not None and rclpy.ok():
            drain(executor)     # a producer delivers what it already published
        if getattr(node, 'exit_now', False):
            status = int(getattr(node, 'exit_status', 0))
        fatal = getattr(node, 'fatal_error', '')
        if fatal:                # a node that stopped itself on an error: one line
            sys.stderr.write(f'{prog}: error: {" ".join(str(fatal).split())}\n')
            status = status or 2
    except (GearTwinError, ParameterException) as exc:
        # a bad parameter value (rclpy names it and the range) or file: one line
        sys.stderr.write(f'{prog}: error: {" ".join(str(exc).split())}\n')
        status = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop.restore()
        blas.restore()
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return status
