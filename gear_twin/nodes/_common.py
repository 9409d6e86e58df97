"""Shared plumbing of the gear_twin nodes: QoS profiles, parameter declaration with
descriptors, stamps, and the flow control that keeps every sample (``/rig/flow``).

Flow control
------------
A producer of a sample stream (gear_dynamics, bag_player) is told, by its
``flow_consumers`` parameter, which nodes must see every sample (by default the recorder
and the LTE estimator). Each such consumer publishes on ``/rig/flow`` a
``std_msgs/Header`` with ``frame_id`` = its node name and ``stamp`` = the newest sample
it has processed (:class:`FlowReporter`: every ``report_every`` samples and at least every
20 ms of wall time while it progresses). The producer (:class:`FlowGate`) publishes a new
sample only while fewer than ``max_lag_steps`` of its samples are newer than the slowest
consumer's report, and starts only when every consumer has reported once (they report
when their subscriptions exist). With reliable QoS and queue depths above
``max_lag_steps`` no sample can be dropped by a full queue. A consumer that stays silent
for ``flow_timeout_s`` while the producer waits is dropped from the wait (logged, counted)
and re-admitted when it reports again.
"""
from __future__ import annotations

import bisect
import math
import time
from typing import Any, Callable, Iterable, Sequence

from builtin_interfaces.msg import Time
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

from gear_twin.io import topics as T

#: history depth of the per-sample streams (must exceed every producer's max_lag_steps)
SAMPLE_DEPTH = 20000
#: default flow-control window (samples a producer may be ahead of its slowest consumer)
DEFAULT_MAX_LAG = 1024


def sample_qos(depth: int = SAMPLE_DEPTH) -> QoSProfile:
    """Per-sample streams: reliable, keep-last ``depth``, transient-local (a subscriber that
    matches a little late still gets what was published before)."""
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def status_qos(depth: int = 1000) -> QoSProfile:
    """Diagnostics, drive state, flow reports: reliable, transient-local."""
    return sample_qos(depth)


def clock_qos(depth: int = 1000) -> QoSProfile:
    """/clock: reliable (the recorder keeps every tick); best-effort subscribers such as
    rclpy's time source are compatible."""
    return QoSProfile(depth=depth, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_metadata(qos: QoSProfile) -> dict[str, Any]:
    """A QoS profile in the rosbag2 metadata layout (for the recorder)."""
    from gear_twin.io.bag.bagio import qos_profile
    return qos_profile(reliable=qos.reliability == ReliabilityPolicy.RELIABLE,
                       depth=qos.depth,
                       transient_local=qos.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                       keep_all=qos.history == HistoryPolicy.KEEP_ALL)


# --------------------------------------------------------------------------- stamps
def to_stamp(ns: int) -> Time:
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_stamp(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def steady_clock() -> Clock:
    """A clock for wall-time timers that must run whatever the simulated time does."""
    return Clock(clock_type=ClockType.STEADY_TIME)


# --------------------------------------------------------------------------- parameters
def float_param(node: Node, name: str, default: float, lo: float, hi: float,
                description: str, *, read_only: bool = False) -> float:
    """Declare a double parameter with a FloatingPointRange [lo, hi]; returns its value."""
    d = ParameterDescriptor(
        name=name, type=ParameterType.PARAMETER_DOUBLE, description=description,
        read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                 step=0.0)])
    return float(node.declare_parameter(name, float(default), d).value)


def int_param(node: Node, name: str, default: int, lo: int, hi: int, description: str,
              *, read_only: bool = False) -> int:
    """Declare an integer parameter with an IntegerRange [lo, hi]; returns its value."""
    d = ParameterDescriptor(
        name=name, type=ParameterType.PARAMETER_INTEGER, description=description,
        read_only=read_only,
        integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)])
    return int(node.declare_parameter(name, int(default), d).value)


def bool_param(node: Node, name: str, default: bool, description: str,
               *, read_only: bool = False) -> bool:
    d = ParameterDescriptor(name=name, type=ParameterType.PARAMETER_BOOL,
                            description=description, read_only=read_only)
    return bool(node.declare_parameter(name, bool(default), d).value)


def str_param(node: Node, name: str, default: str, description: str, *,
              choices: Sequence[str] | None = None, read_only: bool = False) -> str:
    """Declare a string parameter; ``choices`` are listed in the description and checked
    by :func:`check_choice` in the node's validation callback."""
    d = ParameterDescriptor(name=name, type=ParameterType.PARAMETER_STRING,
                            description=description, read_only=read_only,
                            additional_constraints=(f"one of: {', '.join(choices)}"
                                                    if choices else ''))
    return str(node.declare_parameter(name, str(default), d).value)


def array_param(node: Node, name: str, default: Sequence[Any], kind: str,
                description: str, *, constraints: str = '',
                read_only: bool = False) -> list[Any]:
    """Declare a ``double`` / ``string`` / ``integer`` array parameter.

    rclpy types an empty list as a byte array and then refuses any other value, so the
    arrays are declared with dynamic typing and their element types are checked by a
    validation callback (an empty list of any array type is accepted as empty; integer
    lists are accepted for double arrays, as YAML writes ``[100, 150]``).
    """
    if kind not in _ARRAY_CHECK:
        raise ValueError(f'array kind {kind!r}')
    kinds = node.__dict__.setdefault('_gear_twin_array_kinds', {})
    if not kinds:
        node.add_on_set_parameters_callback(lambda params: _check_arrays(kinds, params))
    kinds[name] = kind
    d = ParameterDescriptor(name=name, description=f'{description} ({kind} array)',
                            additional_constraints=constraints, read_only=read_only,
                            dynamic_typing=True)
    conv = {'double': float, 'string': str, 'integer': int}[kind]
    value = node.declare_parameter(name, [conv(v) for v in default], d).value
    return [conv(v) for v in (value or [])]


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


_ARRAY_CHECK = {
    'double': _is_number,
    'integer': lambda v: isinstance(v, int) and not isinstance(v, bool),
    'string': lambda v: isinstance(v, str),
}


def _check_arrays(kinds: dict[str, str], params) -> SetParametersResult:
    for p in params:
        kind = kinds.get(p.name)
        if kind is None:
            continue
        v = p.value
        if v is None or (hasattr(v, '__len__') and len(v) == 0):
            continue
        if isinstance(v, (str, bytes)) or not hasattr(v, '__iter__') or \
                not all(_ARRAY_CHECK[kind](x) for x in v):
            return result(f'parameter {p.name} = {v!r}: must be a list of {kind} values')
    return result(None)


def array_value(node: Node, name: str) -> list[Any]:
    """The value of an array parameter as a plain list (empty for an empty value)."""
    v = node.get_parameter(name).value
    return list(v) if v is not None and not isinstance(v, (str, bytes)) else []


def check_choice(name: str, value: Any, choices: Sequence[str]) -> str | None:
    """A rejection reason if ``value`` is not one of ``choices`` (else None)."""
    if value not in choices:
        return f"parameter {name} = {value!r}: must be one of {', '.join(choices)}"
    return None


def check_array_range(name: str, values: Iterable[Any], lo: float, hi: float,
                      unit: str = '', nonempty: bool = False) -> str | None:
    """A rejection reason if any value of an array parameter is outside [lo, hi]."""
    values = list(values)
    if nonempty and not values:
        return f'parameter {name} = []: must not be empty'
    for v in values:
        if not (isinstance(v, (int, float)) and math.isfinite(v) and lo <= v <= hi):
            u = f' {unit}' if unit else ''
            return f'parameter {name} contains {v!r}: every value must be in [{lo:g}, {hi:g}]{u}'
    return None


def validate_startup(node: Node, validate: Callable[[list], SetParametersResult]) -> None:
    """Run a node's validation callback on every declared parameter (the start-up values
    of the params file / ``-p`` overrides), as it runs on later updates; a refusal raises
    :class:`~gear_twin.errors.GearTwinError` with the reason (one line at start-up)."""
    from gear_twin.errors import GearTwinError

    params = [node.get_parameter(name) for name in sorted(node._parameters)]
    res = validate(params)
    if not res.successful:
        raise GearTwinError(res.reason)


def result(reason: str | None) -> SetParametersResult:
    """SetParametersResult: successful when ``reason`` is None."""
    return SetParametersResult(successful=reason is None, reason=reason or '')


# --------------------------------------------------------------------------- flow control
class FlowReporter:
    """Consumer side of the flow control: call :meth:`note` with each processed stamp."""

    def __init__(self, node: Node, *, report_every: int = 256, period_s: float = 0.02,
                 name: str | None = None) -> None:
        self.node = node
        self.name = name or node.get_name()
        self.report_every = max(1, int(report_every))
        self.pub = node.create_publisher(Header, T.FLOW, status_qos(100))
        self.last_ns = -1
        self._reported_ns = -2
        self._since = 0
        self.reports = 0
        self.timer = node.create_timer(period_s, self._tick, clock=steady_clock())
        self.report()  # "ready": the consumer's subscriptions exist

    def note(self, stamp_ns: int) -> None:
        if stamp_ns > self.last_ns:
            self.last_ns = stamp_ns
        self._since += 1
        if self._since >= self.report_every:
            self.report()

    def report(self) -> None:
        msg = Header(frame_id=self.name, stamp=to_stamp(max(self.last_ns, 0)))
        self.pub.publish(msg)
        self._reported_ns = self.last_ns
        self._since = 0
        self.reports += 1

    def _tick(self) -> None:
        if self.last_ns != self._reported_ns:
            self.report()


class FlowGate:
    """Producer side of the flow control (see the module docstring)."""

    def __init__(self, node: Node, consumers: Sequence[str], *,
                 max_lag: int = DEFAULT_MAX_LAG, timeout_s: float = 10.0) -> None:
        self.node = node
        self.consumers = [c for c in consumers if c]
        self.max_lag = int(max_lag)
        self.timeout_s = float(timeout_s)
        self.progress: dict[str, int] = {}
        self.heard: dict[str, float] = {}
        self.dropped: set[str] = set()
        self.drop_events = 0
        self._stamps: list[int] = []   # published stamps newer than the slowest report
        self._waiting_since: float | None = None
        self.sub = node.create_subscription(Header, T.FLOW, self._on_flow, status_qos(100))

    def _on_flow(self, msg: Header) -> None:
        name = msg.frame_id
        if name not in self.consumers:
            return
        ns = from_stamp(msg.stamp)
        self.progress[name] = max(ns, self.progress.get(name, -1))
        self.heard[name] = time.monotonic()
        if name in self.dropped:
            self.dropped.discard(name)
            self.node.get_logger().info(f'flow consumer {name} is back')

    @property
    def active(self) -> list[str]:
        return [c for c in self.consumers if c not in self.dropped]

    def ready(self) -> bool:
        """Every consumer has reported at least once (or was dropped after the timeout)."""
        missing = [c for c in self.active if c not in self.progress]
        if missing:
            self._check_timeout(missing)
            return False
        return True

    def slowest(self) -> int | None:
        act = [self.progress[c] for c in self.active if c in self.progress]
        return min(act) if act else None

    def lag(self) -> int:
        """Published samples newer than the slowest consumer's report."""
        low = self.slowest()
        if low is None:
            return len(self._stamps)
        cut = bisect.bisect_right(self._stamps, low)
        if cut:
            del self._stamps[:cut]
        return len(self._stamps)

    def allowance(self) -> int:
        """How many more samples may be published now (0: wait)."""
        if not self.consumers:
            return self.max_lag
        if not self.ready():
            return 0
        room = self.max_lag - self.lag()
        if room <= 0:
            low = self.slowest()
            slow = [c for c in self.active if self.progress.get(c, -1) == low]
            self._check_timeout(slow)
            return 0
        self._waiting_since = None
        return room

    def published(self, stamps_ns: Iterable[int]) -> None:
        if self.consumers:
            self._stamps.extend(int(s) for s in stamps_ns)

    def _check_timeout(self, suspects: list[str]) -> None:
        now = time.monotonic()
        if self._waiting_since is None:
            self._waiting_since = now
            return
        if now - self._waiting_since < self.timeout_s:
            return
        for c in suspects:
            if now - self.heard.get(c, self._waiting_since) >= self.timeout_s:
                self.dropped.add(c)
                self.drop_events += 1
                self.node.get_logger().warning(
                    f'flow consumer {c} silent for {self.timeout_s:g} s: no longer waited for')
        self._waiting_since = None

    def drained(self) -> bool:
        """True when every active consumer has reported the last published sample."""
        return not self.consumers or self.lag() == 0

    def wait_drained(self, executor, publishers=(), timeout_s: float = 5.0) -> bool:
        """Spin ``executor`` until every consumer has caught up and the ``publishers``
        are acknowledged (reliable QoS), at most ``timeout_s`` wall seconds."""
        from rclpy.duration import Duration

        end = time.monotonic() + timeout_s
        while not self.drained() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.02)
        ok = self.drained()
        for pub in publishers:
            left = max(0.0, end - time.monotonic())
            ok = pub.wait_for_all_acked(Duration(seconds=min(1.0, left) or 0.01)) and ok
        return ok


def declare_flow_params(node: Node, default_consumers: Sequence[str]) -> None:
    """The flow-control parameters shared by producers."""
    array_param(node, 'flow_consumers', list(default_consumers), 'string',
                'nodes that must see every sample (they report on /rig/flow); '
                'empty: no flow control')
    int_param(node, 'max_lag_steps', DEFAULT_MAX_LAG, 1, SAMPLE_DEPTH // 2,
              'samples the producer may be ahead of its slowest flow consumer '
              '(<= half the queue depth)')
    float_param(node, 'flow_timeout_s', 10.0, 0.1, 3600.0,
                'wall seconds a silent consumer is waited for before it is dropped')


def make_gate(node: Node) -> FlowGate:
    return FlowGate(node, node.get_parameter('flow_consumers').value or [],
                    max_lag=node.get_parameter('max_lag_steps').value,
                    timeout_s=node.get_parameter('flow_timeout_s').value)


def diagnostic(stamp_ns: int, name: str, values: Iterable[tuple[str, Any]], *,
               level: int = 0, message: str = '', hardware_id: str = 'gear_twin'):
    """A diagnostic_msgs/DiagnosticArray with one status."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    arr.header.stamp = to_stamp(stamp_ns)
    arr.header.frame_id = T.FRAME_ID
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message,
                          hardware_id=hardware_id)
    st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values]
    arr.status = [st]
    return arr


def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float) or type(v).__name__.startswith('float'):
        return repr(float(v))   # shortest string that round-trips exactly
    if type(v).__name__.startswith(('int', 'uint')):
        return str(int(v))
    return str(v)


def values_dict(status: Any) -> dict[str, str]:
    """key -> value of a diagnostic_msgs/DiagnosticStatus."""
    return {kv.key: kv.value for kv in status.values}


def shutdown_on(node: Node, callback: Callable[[], None]) -> None:
    """Run ``callback`` when the node's context shuts down (SIGINT / SIGTERM)."""
    node.context.on_shutdown(callback)


# --------------------------------------------------------------------------- executors
#: environment variable choosing the executor of the node mains and the rig:
#: ``events`` (default: rclpy.experimental.EventsExecutor, about 6x the message rate of
#: the default executor in Python) or ``single`` (rclpy SingleThreadedExecutor)
EXECUTOR_VAR = 'GEAR_TWIN_EXECUTOR'


def make_executor(context=None):
    """The executor for gear_twin nodes (see :data:`EXECUTOR_VAR`)."""
    import os

    kind = os.environ.get(EXECUTOR_VAR, 'events').strip().lower()
    if kind == 'events':
        try:
            from rclpy.experimental import EventsExecutor
            return EventsExecutor(context=context)
        except ImportError:  # an rclpy without the events executor
            pass
    from rclpy.executors import SingleThreadedExecutor
    return SingleThreadedExecutor(context=context)


class StopOnSignal:
    """SIGINT / SIGTERM during a run set :attr:`signal` instead of raising anywhere (a
    KeyboardInterrupt inside the bag writer could leave a chunk half written); the run
    loop then stops the graph and the recorder finalises the bag. Restored afterwards.
    Only in the main thread (elsewhere signals cannot be handled)."""

    def __init__(self) -> None:
        import signal
        import threading

        self.signal = ''
        self._old: dict[int, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)

    def _handle(self, signum, frame) -> None:
        import signal
        del frame
        self.signal = signal.Signals(signum).name

    def restore(self) -> None:
        import signal
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()



def _init_quietly(init: Callable[[], None]) -> str:
    """Run ``init`` (rclpy.init) with the C-level stderr captured: on success the
    captured text is written out again; on failure it is returned, with the exception,
    as one line (rcl logs its own '[ERROR] ... Failed to parse' line first otherwise)."""
    import os
    import sys
    import tempfile

    sys.stderr.flush()
    with tempfile.TemporaryFile() as cap:
        saved = os.dup(2)
        os.dup2(cap.fileno(), 2)
        error = None
        try:
            init()
        except Exception as exc:  # noqa: BLE001 - reported as one line below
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


def spin_main(node_class, args=None, *, prog: str) -> int:
    """The body of every node's ``main``: network default, init, spin, clean shutdown.

    Ends on SIGINT / SIGTERM (:class:`StopOnSignal`: a flag, never an exception in the
    middle of a callback), an external shutdown or KeyboardInterrupt; the node's
    ``close()`` (if any) runs before ``destroy_node``. A :class:`~gear_twin.errors.GearTwinError` while starting (a
    bad parameter value, a missing file) is printed as one line; exit status 2.
    """
    import sys

    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException

    from gear_twin.errors import GearTwinError
    from gear_twin.runtime.rosenv import ensure_localhost_discovery

    from rclpy.signals import SignalHandlerOptions

    ensure_localhost_discovery()
    failure = _init_quietly(lambda: rclpy.init(args=args,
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


# --------------------------------------------------------------------------- BLAS threads
#: environment variable: OpenBLAS threads while the twin runs (default 1; 0: leave as is)
BLAS_THREADS_VAR = 'GEAR_TWIN_BLAS_THREADS'
_BLAS_FUNCS = (('scipy_openblas_get_num_threads64_', 'scipy_openblas_set_num_threads64_'),
               ('scipy_openblas_get_num_threads', 'scipy_openblas_set_num_threads'),
               ('openblas_get_num_threads64_', 'openblas_set_num_threads64_'),
               ('openblas_get_num_threads', 'openblas_set_num_threads'))


class BlasThreads:
    """Limit the OpenBLAS thread pools loaded in this process (numpy's and scipy's) for
    the duration of a run, and restore them afterwards.

    Why: the twin multiplies many small matrices (22×22 transition matrices, one expm per
    phase step when an operating point changes). With OpenBLAS's default threads on a
    busy 2-core machine one 22×22 ``scipy.linalg.expm`` took 7.6 ms instead of 0.04 ms
    single-threaded, and a 35-point sweep spent 16 of its 40 s there. Uses the libraries'
    own ``*_set_num_threads`` entry points (found through /proc/self/maps); where that is
    not possible it does nothing.
    """

    def __init__(self, n: int | None = None) -> None:
        import ctypes
        import os

        if n is None:
            try:
                n = int(os.environ.get(BLAS_THREADS_VAR, '1'))
            except ValueError:
                n = 1
        self._restore: list[tuple[Callable[[int], Any], int]] = []
        if n <= 0:
            return
        try:
            import numpy  # noqa: F401  (loads numpy's OpenBLAS)
            paths = set()
            with open('/proc/self/maps') as maps:
                for line in maps:
                    name = line.split()[-1] if line.split() else ''
                    if 'openblas' in name.lower() and '.so' in name:
                        paths.add(name)
        except OSError:
            return
        for path in sorted(paths):
            try:
                lib = ctypes.CDLL(path)
            except OSError:
                continue
            for get_name, set_name in _BLAS_FUNCS:
                get = getattr(lib, get_name, None)
                put = getattr(lib, set_name, None)
                if get is None or put is None:
                    continue
                get.restype = ctypes.c_int
                old = int(get())
                put(ctypes.c_int(n))
                self._restore.append((put, old))
                break

    def restore(self) -> None:
        import ctypes
        for put, old in self._restore:
            put(ctypes.c_int(old))
        self._restore.clear()
