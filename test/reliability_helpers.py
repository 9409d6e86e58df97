"""Helpers of the reliability suite (issue 7): run the CLI and judge its error output,
hypothesis strategies for configs and CSV logs, fabricated and damaged bags, and the
ROS plumbing of the node tests (a private context, bounded spinning, subprocess nodes,
RSS sampling).

Nothing here starts rclpy at import time; the ROS helpers import it lazily so that the
non-ROS tests never touch DDS.
"""
from __future__ import annotations

import contextlib
import io
import math
import os
import random
import re
import signal
import subprocess
import sys
import time
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterable, Sequence

REPO_ROOT = Path(__file__).resolve().parents[1]

#: progress lines the commands write on stderr (``gear-twin: analyze: reading X``); they
#: are not error output. ``gear-twin: error: ...`` is the one error line.
_PROGRESS = re.compile(r"^gear-twin: (?!error:)[\w-]+: ")


# --------------------------------------------------------------------------- CLI runs
@dataclass
class CliRun:
    """Outcome of one ``gear-twin`` invocation."""

    argv: list[str]
    rc: int | None
    stdout: str
    stderr: str
    seconds: float

    @property
    def error_lines(self) -> list[str]:
        """stderr lines that are not progress lines (blank lines dropped)."""
        return [ln for ln in self.stderr.splitlines()
                if ln.strip() and not _PROGRESS.match(ln)]

    def describe(self) -> str:
        return (f"gear-twin {' '.join(self.argv)} -> rc {self.rc} in {self.seconds:.2f} s\n"
                f"--- stderr ---\n{self.stderr[-3000:]}\n--- stdout ---\n{self.stdout[-500:]}")


class _Hung(BaseException):
    """Raised by the alarm when an in-process CLI run exceeds its time limit."""


@contextlib.contextmanager
def _alarm(seconds: float):
    if seconds is None or seconds <= 0 or not hasattr(signal, "SIGALRM"):
        yield
        return

    def on_alarm(signum, frame):
        raise _Hung(f"no answer within {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_cli(argv: Sequence[str], timeout_s: float = 60.0) -> CliRun:
    """``gear_twin.cli.main.main(argv)`` in this process, as the console script runs it.

    stdout / stderr are captured; Python warnings are rendered into stderr exactly as the
    interpreter would print them (``file:line: Category: message`` + source line), and an
    exception escaping ``main`` is rendered as the traceback the interpreter would print
    (exit status 1) - so ``'Traceback' in run.stderr`` means a real run shows one.
    A run longer than ``timeout_s`` is stopped (rc None, 'HUNG' in stderr).
    """
    from gear_twin.cli.main import main

    argv = [str(a) for a in argv]
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    rc: int | None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                with _alarm(timeout_s):
                    rc = main(argv)
            except SystemExit as exc:
                rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None
                                                                 else 1)
            except _Hung as exc:
                rc = None
                err.write(f"HUNG: {exc}\n")
            except Exception:
                err.write(traceback.format_exc())
                rc = 1
    text = err.getvalue()
    for w in caught:
        text += warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line)
    return CliRun(argv, rc, out.getvalue(), text, time.perf_counter() - t0)


def run_cli_process(argv: Sequence[str], timeout_s: float = 60.0,
                    cwd: str | Path | None = None) -> CliRun:
    """``python -m gear_twin.cli.main argv`` in a subprocess (the real process boundary)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT)] + [p for p in
                                         env.get("PYTHONPATH", "").split(os.pathsep) if p])
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "gear_twin.cli.main", *map(str, argv)],
                              capture_output=True, text=True, timeout=timeout_s, env=env,
                              cwd=str(cwd or REPO_ROOT), stdin=subprocess.DEVNULL)
        return CliRun(list(map(str, argv)), proc.returncode, proc.stdout, proc.stderr,
                      time.perf_counter() - t0)
    except subprocess.TimeoutExpired as exc:
        def txt(b):
            return b.decode(errors="replace") if isinstance(b, bytes) else (b or "")
        return CliRun(list(map(str, argv)), None, txt(exc.stdout),
                      txt(exc.stderr) + f"\nHUNG: no answer within {timeout_s:g} s\n",
                      time.perf_counter() - t0)


def assert_one_line_error(run: CliRun, *expected: str) -> str:
    """The run failed cleanly: non-zero status, no traceback, nothing on stdout, exactly
    one error line ``gear-twin: error: ...`` (progress lines aside) that contains every
    ``expected`` substring (the key / option and the value). Returns the line."""
    assert run.rc is not None, run.describe()
    assert run.rc != 0, run.describe()
    assert "Traceback" not in run.stderr, run.describe()
    assert run.stdout == "", run.describe()
    lines = run.error_lines
    assert len(lines) == 1, f"expected one error line, got {len(lines)}\n{run.describe()}"
    line = lines[0]
    assert line.startswith("gear-twin: error: "), run.describe()
    for e in expected:
        assert e in line, f"{e!r} not in the error line {line!r}"
    return line


# --------------------------------------------------------------------------- strategies
def yaml_scalars():
    """Scalars a YAML file can hold (and a few it cannot: NaN/inf floats, huge ints)."""
    from hypothesis import strategies as st
    return st.one_of(
        st.none(), st.booleans(),
        st.integers(min_value=-10**30, max_value=10**30),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=12),
        st.sampled_from(["", "abc", "1e400", "-0", "nan", ".inf", "8.08e8", "right",
                         "left", "base", "secant", "cm", "scheme1", "22", "2.0"]),
    )


def yaml_trees(max_leaves: int = 12):
    """Random YAML-able trees (mappings with text / int keys, lists, scalars)."""
    from hypothesis import strategies as st
    keys = st.one_of(st.text(max_size=10), st.integers(-5, 5),
                     st.sampled_from(DEFAULT_KEYS))
    return st.recursive(
        yaml_scalars(),
        lambda kids: st.one_of(st.lists(kids, max_size=4),
                               st.dictionaries(keys, kids, max_size=4)),
        max_leaves=max_leaves)


#: every key of the embedded default (section names and their keys), for mutations
DEFAULT_KEYS = ("gear_pair", "material", "basic_rack", "supports", "dynamics", "ltca",
                "modification", "operating", "lte_experiment", "grating", "optimizer",
                "schemes", "paper_reference", "teeth", "hand", "normal_module_mm",
                "normal_pressure_angle_deg", "helix_angle_deg", "face_width_mm",
                "profile_shift", "center_distance_mm", "tip_diameter_mm",
                "bore_diameter_mm", "youngs_modulus_GPa", "poisson_ratio",
                "density_kg_m3", "addendum_coefficient", "dedendum_coefficient",
                "root_radius_coefficient", "radial_N_per_m", "axial_N_per_m",
                "tilt_Nm_per_rad", "damping_ratio", "mesh_damping_ratio",
                "helix_projection", "harmonics", "mass_kg", "polar_inertia_kg_m2",
                "diametral_inertia_kg_m2", "positions_per_mesh_cycle",
                "points_per_contact_line", "fit_loads_Nm", "stiffness_definition",
                "axial_length_unit", "bounds", "tip_relief_um", "crown_um", "loads_Nm",
                "speeds_rpm", "weights", "torque_Nm", "speed_rpm", "scheme", "lines",
                "interpolation", "accuracy_arcsec", "error_harmonics", "noise_arcsec",
                "seed", "population", "generations", "name", "label", "a", "b")


def paths_of(tree: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys / indices) into a nested mapping / list."""
    out = [prefix]
    if isinstance(tree, dict):
        for k, v in tree.items():
            out += paths_of(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += paths_of(v, prefix + (i,))
    return out


def mutate(tree: Any, path: tuple, kind: str, value: Any) -> Any:
    """A deep copy of ``tree`` with the node at ``path`` replaced (``set``), deleted
    (``delete``), or given an extra key (``add``, mappings only) / wrapped in a list
    (``wrap``)."""
    import copy
    root = copy.deepcopy(tree)
    if not path:
        return value if kind in ("set", "add") else [root]
    parent = root
    for k in path[:-1]:
        parent = parent[k]
    last = path[-1]
    if kind == "set":
        parent[last] = value
    elif kind == "delete":
        del parent[last]
    elif kind == "wrap":
        parent[last] = [parent[last]]
    elif kind == "add":
        node = parent[last]
        if isinstance(node, dict):
            node[str(value)[:10] or "x"] = 1
        else:
            parent[last] = value
    return root


def csv_texts():
    """Random grating-log CSV text, mostly close to valid (so that both the rejections and
    the accepted path are exercised): a header of the real columns in any order (or of
    bogus names), a units line (valid, or with junk entries), a teeth line, rows of
    numbers with increasing (sometimes repeated / decreasing) time, junk rows, stray
    comments, random delimiters, a BOM or CRLF line ends."""
    from hypothesis import strategies as st

    unit_of = {"time": ["s", "ms"], "pinion": ["deg", "rad", "rev", "arcsec"],
               "gear": ["deg", "rad", "rev"], "torque": ["N*m", "kNm"],
               "brake_torque": ["N*m"], "speed": ["rpm", "rad/s"],
               "gear_speed": ["rpm", "Hz"]}
    bogus_cols = st.lists(st.sampled_from(["time", "t", "pinion", "gear", "phi1", "phi2",
                                           "torque", "bogus", "", "1.0"]), max_size=6)
    cell = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                     st.integers(-10**6, 10**6).map(str),
                     st.sampled_from(["", "nan", "inf", "-inf", "1e400", "x", "1,5",
                                      "0x10", " 3 ", "\u00b5"]))

    @st.composite
    def build(draw):
        delim = draw(st.sampled_from([",", ",", ";", "\t", " "]))
        def often(k):   # True with probability k / (k + 1) (hypothesis' integers are
            return draw(st.sampled_from([True] * k + [False]))   # biased to the ends)

        if often(6):
            extra = draw(st.lists(st.sampled_from(["torque", "brake_torque", "speed",
                                                   "gear_speed"]), unique=True,
                                  max_size=4))
            header = draw(st.permutations(["time", "pinion", "gear"] + extra))
        else:
            header = draw(bogus_cols)
        lines = []
        if often(5):
            entries = [f"{c}={draw(st.sampled_from(unit_of.get(c, ['s'])))}"
                       for c in header if c in unit_of and often(25)]
            if not often(8):
                entries.append(draw(st.sampled_from(["junk", "=", "gear=", "speed=furlong",
                                                     "nope=s"])))
            lines.append("# units: " + " ".join(entries))
        teeth = draw(st.sampled_from([None] * 9 + ["22 59"] * 8 + ["0 5", "x", "22"]))
        if teeth is not None:
            lines.append(f"# teeth: {teeth}")
        if header or draw(st.booleans()):
            lines.append(delim.join(header))
        n = draw(st.sampled_from([8, 12, 3, 2, 15, 1, 0]))
        width = max(1, len(header))
        t = 0.0
        for _ in range(n):
            if not often(12):
                lines.append(delim.join(draw(st.lists(cell, max_size=7))))
            else:
                t += draw(st.sampled_from([0.004] * 15 + [0.0, -0.004, 1e-9]))
                vals = [f"{t:.6f}"] + [repr(draw(st.floats(-1e3, 1e3)))
                                       for _ in range(width - 1)]
                lines.append(delim.join(vals))
            if not often(9):
                lines.append(draw(st.sampled_from(["# note", "#", "", "   "])))
        text = "\n".join(lines)
        if not often(9):
            text = "\ufeff" + text
        if not often(9):
            text = text.replace("\n", "\r\n")
        return text

    return build()


# --------------------------------------------------------------------------- bags
def write_grating_bag(path: str | Path, *, n: int = 4000, rate_hz: float = 250.0,
                      speed_rpm: float = 14.0, teeth=(22, 59), torque: float = 100.0,
                      amplitude_arcsec: float = 3.0, extra: Callable | None = None,
                      chunk_size: int = 1 << 16, topics_only: Iterable[str] | None = None,
                      bad: dict[int, tuple[float, float, float]] | None = None,
                      order: Sequence[int] | None = None) -> Path:
    """A small twin-like bag: /rig/gratings (pinion, gear with a mesh-order LTE of
    ``amplitude_arcsec``), /rig/drive and /clock (every 5th sample). ``bad`` replaces
    sample i by (t, pinion, gear) as given (NaN, inf, wrong stamps ...); ``order`` is the
    order in which the samples are written (a permutation of range(n); default in
    order). Small chunks (``chunk_size``) so that a truncated copy keeps several complete
    chunks. ``extra(writer, i, ns)`` is called after each sample."""
    from gear_twin.io.bag.messages import clock, joint_state, seconds_to_ns
    from gear_twin.io.bag.writer import BagWriter

    z1, z2 = teeth
    w1 = speed_rpm * 2 * math.pi / 60
    arc = math.pi / 648000
    with BagWriter(path, chunk_size=chunk_size) as w:
        want = set(topics_only) if topics_only is not None else None
        for topic, msgtype in (("/clock", "rosgraph_msgs/msg/Clock"),
                               ("/rig/gratings", "sensor_msgs/msg/JointState"),
                               ("/rig/drive", "sensor_msgs/msg/JointState")):
            if want is None or topic in want:
                w.add_topic(topic, msgtype)
        for i in (order if order is not None else range(n)):
            t = i / rate_hz
            p1 = w1 * t
            p2 = p1 * z1 / z2 + amplitude_arcsec * arc * math.cos(z1 * p1)
            if bad and i in bad:
                t, p1, p2 = bad[i]
            ns = seconds_to_ns(t) if math.isfinite(t) else i
            if "/rig/gratings" in w.topics:
                w.write_message("/rig/gratings", ns, joint_state(
                    ns, ("pinion", "gear"), position=(p1, p2)))
            if i % 5 == 0:
                if "/rig/drive" in w.topics:
                    w.write_message("/rig/drive", ns, joint_state(
                        ns, ("input", "output"), velocity=(w1, w1 * z1 / z2),
                        effort=(torque, torque * z2 / z1)))
                if "/clock" in w.topics:
                    w.write_message("/clock", ns, clock(ns))
            if extra is not None:
                extra(w, i, ns)
    return Path(path)


def mcap_file(bag: str | Path) -> Path:
    files = sorted(Path(bag).glob("*.mcap"))
    assert files, f"no .mcap in {bag}"
    return files[0]


def copy_bag(src: str | Path, dst: str | Path, *, keep_fraction: float | None = None,
             flips: int = 0, seed: int = 0, keep_metadata: bool = True,
             flip_range: tuple[float, float] = (0.0, 1.0)) -> Path:
    """A damaged copy of a bag: the MCAP file cut to ``keep_fraction`` of its bytes and/or
    ``flips`` random bytes inverted within ``flip_range`` (fractions of the file)."""
    src, dst = Path(src), Path(dst)
    dst.mkdir(parents=True)
    f = mcap_file(src)
    data = bytearray(f.read_bytes())
    if keep_fraction is not None:
        data = data[:int(len(data) * keep_fraction)]
    rnd = random.Random(seed)
    lo = int(len(data) * flip_range[0])
    hi = max(int(len(data) * flip_range[1]) - 1, lo + 1)   # a few-byte cut: still one byte
    for _ in range(flips if data else 0):
        i = min(rnd.randrange(lo, hi), len(data) - 1)
        data[i] ^= 0xFF
    name = f"{dst.name}_0.mcap"
    (dst / name).write_bytes(bytes(data))
    meta = src / "metadata.yaml"
    if keep_metadata and meta.is_file():
        (dst / "metadata.yaml").write_text(meta.read_text().replace(f.name, name))
    return dst


# --------------------------------------------------------------------------- processes
def rss_mb(pid: int | str = "self") -> float:
    """Resident set size (MB) of a process, from /proc/<pid>/status (NaN if gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError):
        pass
    return math.nan


def node_env() -> dict[str, str]:
    """Environment of a node subprocess: the repo on the path, loopback discovery."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT)] + [p for p in
                                         env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def start_node(module: str, params: dict[str, Any], *, log: Path,
               use_sim_time: bool = False, params_file: str | Path | None = None
               ) -> subprocess.Popen:
    """``python -m gear_twin.nodes.<module> --ros-args [--params-file F] -p k:=v ...`` in
    the background (its own session, stdout+stderr to ``log``)."""
    args = [sys.executable, "-m", f"gear_twin.nodes.{module}", "--ros-args"]
    if params_file is not None:
        args += ["--params-file", str(params_file)]
    merged = dict(params)
    if use_sim_time:
        merged.setdefault("use_sim_time", True)
    for k, v in merged.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        elif isinstance(v, (list, tuple)):
            v = "[" + ",".join(f"'{x}'" if isinstance(x, str) else repr(x) for x in v) + "]"
        elif isinstance(v, str) and (v == "" or v.strip() != v):
            v = f"'{v}'"          # rcl parses the value as YAML: '' is the empty string
        args += ["-p", f"{k}:={v}"]
    fh = open(log, "w")
    return subprocess.Popen(args, stdout=fh, stderr=subprocess.STDOUT, env=node_env(),
                            cwd=str(REPO_ROOT), stdin=subprocess.DEVNULL,
                            start_new_session=True)


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGINT,
                 timeout_s: float = 20.0) -> int | None:
    """Send ``sig`` to the process (only that pid) and wait; SIGKILL it if it does not end
    within ``timeout_s`` (then the return value is None)."""
    if proc.poll() is not None:
        return proc.returncode
    proc.send_signal(sig)
    try:
        return proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)
        return None


# --------------------------------------------------------------------------- rclpy
class RosHarness:
    """One private rclpy context with an executor, for tests in this process."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        from gear_twin.runtime.rosenv import ensure_localhost_discovery

        assert ensure_localhost_discovery() == "LOCALHOST"
        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.nodes: list[Any] = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def node(self, name: str):
        from rclpy.node import Node
        return self.add(Node(name, context=self.context))

    def spin_until(self, cond: Callable[[], bool], timeout_s: float,
                   step_s: float = 0.01) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if cond():
                return True
            self.executor.spin_once(timeout_sec=step_s)
        return cond()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def call(self, client, request, timeout_s: float = 10.0):
        assert self.spin_until(client.service_is_ready, timeout_s), \
            f"service {client.srv_name} not available"
        fut = client.call_async(request)
        assert self.spin_until(fut.done, timeout_s), f"no answer from {client.srv_name}"
        return fut.result()

    def close(self) -> None:
        for n in self.nodes:
            close = getattr(n, "close", None)
            try:
                if close is not None:
                    close()
                n.destroy_node()
            except Exception:
                pass
        self.executor.shutdown()
        self.rclpy.try_shutdown(context=self.context)


def grating_sample(i: int, *, rate_hz: float = 250.0, speed_rpm: float = 14.0,
                   amp_arcsec: float = 3.0, t0: float = 1.0, teeth=(22, 59)):
    """(stamp ns, pinion rad, gear rad) of sample i of a steady run with a mesh-order LTE."""
    z1, z2 = teeth
    t = t0 + i / rate_hz
    p1 = speed_rpm * 2 * math.pi / 60 * (t - t0)
    return (int(round(t * 1e9)), p1,
            p1 * z1 / z2 + amp_arcsec * math.pi / 648000 * math.cos(z1 * p1))


def publish_gratings(ros: RosHarness, node, pub, gate, first: int, n: int, *,
                     timeout_s: float = 120.0, batch: int = 500) -> tuple[int, float]:
    """Publish samples first .. first+n-1 (:func:`grating_sample`) on ``pub`` as fast as
    the flow gate allows (``gate`` None: no flow control). Returns (published, seconds)."""
    from sensor_msgs.msg import JointState

    from gear_twin.nodes.qos import to_stamp

    msg = JointState()
    msg.name = ["pinion", "gear"]
    i, end = first, first + n
    t0 = time.monotonic()
    while i < end and time.monotonic() - t0 < timeout_s:
        room = gate.allowance() if gate is not None else batch
        k = min(room, end - i, batch)
        if k <= 0:
            ros.executor.spin_once(timeout_sec=0.001)
            continue
        stamps = []
        for _ in range(k):
            ns, p1, p2 = grating_sample(i)
            msg.header.stamp = to_stamp(ns)
            msg.position = [p1, p2]
            pub.publish(msg)
            stamps.append(ns)
            i += 1
        if gate is not None:
            gate.published(stamps)
        ros.executor.spin_once(timeout_sec=0)
    return i - first, time.monotonic() - t0


class RssSampler:
    """Samples the RSS (MB) of some pids every ``period_s`` in a thread."""

    def __init__(self, pids: dict[str, int | str], period_s: float = 0.5) -> None:
        import threading
        self.pids = pids
        self.period_s = period_s
        self.samples: list[tuple[float, dict[str, float]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = time.monotonic()
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.samples.append((time.monotonic() - self.t0,
                                 {k: rss_mb(p) for k, p in self.pids.items()}))
            self._stop.wait(self.period_s)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)

    def series(self, name: str) -> list[float]:
        return [s[name] for _t, s in self.samples if not math.isnan(s[name])]


# --------------------------------------------------------------------------- sockets, polling
def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def wait_until(cond, timeout_s: float = 5.0) -> bool:
    """Poll ``cond()`` every 10 ms (wall clock) until true or ``timeout_s``; its last value."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not cond():
        time.sleep(0.01)
    return cond()
