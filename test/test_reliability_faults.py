"""Reliability (issue 7, parts 3 and 4): killed, interrupted and restarted nodes, and a
sustained stream on loopback.

The nodes run as real processes (``python -m gear_twin.nodes.<node> --ros-args ...``,
exactly what the console scripts run), the test process publishes / listens through DDS;
everything in the loopback-only network namespace (tests marked ``ros``), with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, bounded loops and wall-time limits.

Measured figures are printed (``-s`` shows them) and written to
``$GEAR_TWIN_RELIABILITY_LOG`` (a JSON-lines file) when that is set; docs/reliability.md
quotes them.
"""
from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from reliability_helpers import (REPO_ROOT, RosHarness, RssSampler, grating_sample,
                                 publish_gratings, run_cli, start_node, stop_process)

pytestmark = pytest.mark.ros

PARAMS_FILE = REPO_ROOT / "config" / "twin_params.yaml"
#: grating samples of the full sustained-stream test (at least 200 000; ``slow``)
LOAD_SAMPLES = int(os.environ.get("GEAR_TWIN_LOAD_SAMPLES", "200000"))
#: grating samples of its default-suite form: the same assertions (every sample recorded
#: and estimated, none rejected, the LTE, a flat recorder RSS) on a tenth of the stream,
#: ~10 s instead of ~75 s on the shared machine; the full size runs with ``-m slow``
DEFAULT_LOAD_SAMPLES = 20_000


def report(name: str, **values) -> None:
    line = json.dumps({"test": name, **values}, default=str)
    print(line)
    log = os.environ.get("GEAR_TWIN_RELIABILITY_LOG")
    if log:
        with open(log, "a") as fh:
            fh.write(line + "\n")


@pytest.fixture
def ros():
    h = RosHarness()
    try:
        yield h
    finally:
        h.close()


@pytest.fixture
def procs():
    started: list = []
    yield started
    for p in started:           # only the processes this test started, by pid
        stop_process(p, signal.SIGKILL, 5)


def _log_text(path: Path) -> str:
    return path.read_text(errors="replace") if path.exists() else ""


def _source(ros, consumers):
    """A grating publisher with the twin's flow control (it waits for ``consumers``)."""
    from sensor_msgs.msg import JointState

    from gear_twin.io import topics as T
    from gear_twin.nodes.flow import DEFAULT_MAX_LAG, FlowGate
    from gear_twin.nodes.qos import sample_qos

    node = ros.node("grating_source")
    pub = node.create_publisher(JointState, T.GRATINGS, sample_qos())
    gate = FlowGate(node, consumers, max_lag=DEFAULT_MAX_LAG, timeout_s=60.0)
    assert ros.spin_until(lambda: gate.ready() and
                          pub.get_subscription_count() >= len(consumers), 30.0), \
        "the consumers never reported on /rig/flow"
    return node, pub, gate


# --------------------------------------------------------------------------- SIGKILL
FLUSH_S = 0.5


def test_recorder_sigkill_loses_at_most_the_last_flush_interval(ros, procs, tmp_path):
    """The recorder (flush_period_s = 0.5 s) records 5000 samples, which it confirms on
    /rig/flow; 3 flush periods later 3000 more are sent and the recorder is killed with
    SIGKILL at once. The unfinished bag (no metadata.yaml) is refused by analyze with a
    hint; ``gear_twin.io.bag.recover.recover`` rebuilds a bag holding every one of the first 5000
    samples, unchanged and in order (plus whatever of the last burst was flushed)."""
    from gear_twin.io.bag.reader import read_bag
    from gear_twin.io.bag.recover import recover

    bag = tmp_path / "killed"
    rec = start_node("recorder", {"output": str(bag), "flush_period_s": FLUSH_S},
                     log=tmp_path / "recorder.log")
    procs.append(rec)
    node, pub, gate = _source(ros, ["recorder"])
    n1, _ = publish_gratings(ros, node, pub, gate, 0, 5000)
    assert ros.spin_until(gate.drained, 30.0), "recorder did not confirm the first 5000"
    ros.spin_for(3 * FLUSH_S)
    n2, _ = publish_gratings(ros, node, pub, None, n1, 3000)
    rec.send_signal(signal.SIGKILL)
    rec.wait(10)
    assert rec.returncode == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()

    run = run_cli(["analyze", bag])
    assert run.rc == 2 and "Traceback" not in run.stderr and "recover" in run.stderr, \
        run.describe()

    res = recover(bag, tmp_path / "recovered")
    data = read_bag(res["bag"], topics=["/rig/gratings"])["/rig/gratings"]
    got = len(data)
    assert n1 <= got <= n1 + n2, (n1, got)
    pos = data.field("position")
    for i in range(n1):         # every confirmed sample, bit for bit
        ns, p1, p2 = grating_sample(i)
        assert data.log_time_ns[i] == ns and pos[i, 0] == p1 and pos[i, 1] == p2, i
    assert (data.log_time_ns[1:] > data.log_time_ns[:-1]).all()
    report("recorder_sigkill", flush_period_s=FLUSH_S, confirmed_before_kill=n1,
           sent_in_last_burst=n2, recovered=got, recovered_of_last_burst=got - n1,
           stopped_at=res.get("stopped_at"))


# --------------------------------------------------------------------------- SIGINT / SIGTERM
#: the producer first, so that its tail can reach the recorder; the recorder last
NODES = ("gear_dynamics", "lte_estimator", "motor_torque", "optimizer", "recorder")


@pytest.fixture(scope="module", params=[signal.SIGINT, signal.SIGTERM],
                ids=["SIGINT", "SIGTERM"])
def signal_run(request, tmp_path_factory):
    """The twin graph as five processes (config/twin_params.yaml), running flat out; each
    node in turn gets the signal while the others keep running (gear_dynamics first, then
    2 s for its last samples to reach the consumers, the recorder last). Returns the exit
    statuses, the outputs and the recorded counts."""
    from sensor_msgs.msg import JointState

    from gear_twin.io.bag.reader import bag_counts
    from gear_twin.io import topics as T
    from gear_twin.nodes.qos import sample_qos

    sig = request.param
    tmp = tmp_path_factory.mktemp(signal.Signals(sig).name)
    bag = tmp / "bag"
    params = {"recorder": {"output": str(bag)}, "gear_dynamics": {"steps_per_mesh": 16}}
    started = {n: start_node(n, params.get(n, {}), log=tmp / f"{n}.log",
                             params_file=PARAMS_FILE) for n in NODES}
    ros = RosHarness()
    out = {"sig": sig, "rc": {}, "log": {}, "bag": bag}
    try:
        seen = {"n": 0}
        ros.node("listener").create_subscription(
            JointState, T.GRATINGS, lambda m: seen.__setitem__("n", seen["n"] + 1),
            sample_qos())
        streamed = ros.spin_until(lambda: seen["n"] >= 1000, 45.0)
        assert streamed, "the graph never streamed:\n" + "\n".join(
            f"--- {n}\n{_log_text(tmp / f'{n}.log')[-1500:]}" for n in NODES)
        for name in NODES:
            ros.spin_for(2.0 if name == "lte_estimator" else 0.3)
            t0 = time.monotonic()
            out["rc"][name] = stop_process(started[name], sig, timeout_s=10.0)
            out.setdefault("seconds", {})[name] = time.monotonic() - t0
            out["log"][name] = _log_text(tmp / f"{name}.log")
    finally:
        ros.close()
        for p in started.values():
            stop_process(p, signal.SIGKILL, 5)
    out["counts"] = bag_counts(bag) if (bag / "metadata.yaml").exists() else {}
    return out


def test_signal_every_node_exits_cleanly(signal_run):
    """SIGINT / SIGTERM: each node exits with status 0 within 10 s and prints no
    traceback; the recorder (signalled last) leaves a complete bag: metadata.yaml whose
    counts equal what an independent MCAP decoder (mcap-ros2-support) reads, and that
    ``gear-twin analyze`` analyses."""
    from gear_twin.io.bag.reader import mcap_ros2_counts

    problems = []
    for name in NODES:
        rc, log = signal_run["rc"][name], signal_run["log"][name]
        if rc != 0:
            problems.append(f"{name}: exit status {rc}")
        if "Traceback" in log or "Exception in" in log:
            problems.append(f"{name}: traceback in its output:\n{log[-1200:]}")
    assert not problems, "\n".join(problems)
    meta = signal_run["counts"]
    assert meta.get("/rig/gratings", 0) > 1000, meta
    assert mcap_ros2_counts(signal_run["bag"]) == {t: n for t, n in meta.items() if n}
    run = run_cli(["analyze", signal_run["bag"], "--json"])
    assert run.rc == 0, run.describe()
    report(f"signal_{signal.Signals(signal_run['sig']).name}", recorded=meta,
           stop_seconds={k: round(v, 2) for k, v in signal_run["seconds"].items()})


def test_signal_gear_dynamics_delivers_its_tail(signal_run):
    """gear_dynamics publishes one /rig/gratings, /rig/truth and /rig/loa_accel message
    per step: after its signal (and 2 s), the recorder holds the same number of each, and
    the estimator's /rig/lte one per grating sample."""
    c = signal_run["counts"]
    assert c["/rig/gratings"] == c["/rig/truth"] == c["/rig/loa_accel"] == c["/rig/lte"], c


# --------------------------------------------------------------------------- load
#: wall seconds both consumers are stopped (SIGSTOP) while the first flow window is sent:
#: their subscriptions are still the best-effort probes then (the source starts as soon as
#: it sees them matched), which drop what a stalled reader cannot hold; before the probe
#: held its messages the successor's replay filled those holes after newer samples, and
#: the estimator refused them as out of order (25-513 of 5000 /rig/lte missing, 3 of 3
#: runs; 179 of 200 000 in the unstalled run at machine load 4.8)
STALL_S = 0.5


def _bag_stamps(bag: Path, topic: str) -> list[int]:
    """The header stamps of ``topic`` in the order the recorder wrote them (file order,
    not sorted by time: an order break shows)."""
    from mcap.reader import make_reader

    from gear_twin.io.bag.messages import stamp_ns_from_cdr
    from gear_twin.io.bag.scan import mcap_files

    out = []
    for f in mcap_files(bag):
        with open(f, "rb") as fh:
            for _s, _c, m in make_reader(fh).iter_messages(topics=[topic],
                                                           log_time_order=False):
                out.append(stamp_ns_from_cdr(m.data))
    return out


@pytest.mark.parametrize("n_samples", [
    pytest.param(DEFAULT_LOAD_SAMPLES, id="20k"),
    pytest.param(LOAD_SAMPLES, id="full", marks=pytest.mark.slow)])
def test_sustained_stream_every_sample_recorded_and_estimated(ros, procs, tmp_path,
                                                              n_samples):
    """``n_samples`` grating samples (DEFAULT_LOAD_SAMPLES = 20 000 in ``make test``;
    LOAD_SAMPLES = 200 000, ``slow``, with ``-m slow``) as fast as the publisher can send them
    (reliable QoS, the twin's flow control) to the recorder and the LTE estimator, two
    processes, both stopped for STALL_S while the first flow window goes out (their
    subscriptions still the best-effort probes). The recorder's bag holds every sample
    and every /rig/lte, each once and in order (file order: the stamps of the samples
    sent, exactly), and the /rig/lte the estimator says it sent (``gear_twin.sent``, no
    ``gear_twin.missing``); the estimator counted every one, none rejected, no gap, one
    segment, its LTE is the 6.0″ written into the samples; the rate and the RSS of both
    processes are reported and the recorder's RSS is flat (the last third within 15 MB
    of the first third's max)."""
    from std_srvs.srv import Trigger

    from gear_twin.io.bag.contract import custom_data
    from gear_twin.io.bag.reader import bag_counts
    from gear_twin.io.bag.sent_counts import MISSING_KEY, SENT_KEY
    from gear_twin.nodes.flow import DEFAULT_MAX_LAG

    bag = tmp_path / "load"
    rec = start_node("recorder", {"output": str(bag)}, log=tmp_path / "recorder.log")
    est = start_node("lte_estimator", {"summary_period_s": 0.0},
                     log=tmp_path / "estimator.log")
    procs += [rec, est]
    node, pub, gate = _source(ros, ["recorder", "lte_estimator"])
    rss = RssSampler({"recorder": rec.pid, "lte_estimator": est.pid,
                      "publisher": "self"})
    for p in (rec, est):
        p.send_signal(signal.SIGSTOP)
    try:
        first, _ = publish_gratings(ros, node, pub, gate, 0, DEFAULT_MAX_LAG)
        ros.spin_for(STALL_S)
    finally:
        for p in (rec, est):
            p.send_signal(signal.SIGCONT)
    rest, pub_s = publish_gratings(ros, node, pub, gate, first, n_samples - first,
                                   timeout_s=150)
    sent = first + rest
    assert sent == n_samples, f"only {sent} sent in 150 s"
    assert ros.spin_until(gate.drained, 60.0)
    total_s = time.monotonic() - rss.t0
    res = ros.call(node.create_client(Trigger, "/lte_estimator/summarize"),
                   Trigger.Request(), 60.0)
    summary = json.loads(res.message)
    ros.spin_for(1.0)
    rss.stop()
    assert stop_process(rec, signal.SIGINT, 30) == 0
    assert stop_process(est, signal.SIGINT, 30) == 0
    counts = bag_counts(bag)
    want = [grating_sample(i)[0] for i in range(n_samples)]
    rejected = {k: int(summary[f"rejected_{k}"]) for k in
                ("nonfinite", "out_of_order", "duplicate")}
    assert counts["/rig/gratings"] == n_samples, (counts, rejected)
    assert _bag_stamps(bag, "/rig/gratings") == want
    assert counts["/rig/lte"] == n_samples, (counts, rejected)
    assert _bag_stamps(bag, "/rig/lte") == want
    assert int(summary["samples"]) == int(summary["received"]) == n_samples
    assert sum(rejected.values()) == 0, rejected
    assert int(summary["gaps"]) == 0 and int(summary["segments"]) == 1, summary
    meta = custom_data(bag)
    assert MISSING_KEY not in meta, meta[MISSING_KEY]
    assert json.loads(meta[SENT_KEY])["/rig/lte"] == n_samples
    assert float(summary["ptp_per_mesh_arcsec"]) == pytest.approx(6.0, rel=0.01)
    r = rss.series("recorder")
    third = max(1, len(r) // 3)
    assert max(r[-third:]) <= max(r[:third]) + 15.0, r
    report("sustained_stream", samples=n_samples, stall_s=STALL_S,
           publish_s=round(pub_s, 2), rate_samples_per_s=round(rest / pub_s),
           recorded_messages_per_s=round(2 * n_samples / total_s),
           recorder_rss_mb=[round(min(r)), round(max(r))],
           estimator_rss_mb=[round(min(rss.series("lte_estimator"))),
                             round(max(rss.series("lte_estimator")))],
           bag_mb=round(sum(f.stat().st_size for f in bag.iterdir()) / 2**20, 1),
           recorded=counts)


# --------------------------------------------------------------------------- restart
def test_gear_dynamics_restarted_mid_sweep(ros, procs, tmp_path):
    """A three-load sweep; gear_dynamics (its own process) is killed with SIGKILL in the
    middle of the 300 N m step and started again. The optimizer must notice, retry the
    step, and finish with three rows, none with an error, whose RMS equal those of the
    undisturbed sweep would (within 10 % of the core's harmonic-balance value; the
    undisturbed rows are -0.8, -7.8, -2.7 %). gear_dynamics is paced (real_time_factor
    0.04) so that the kill lands inside the step. Bounded: 40 s (undisturbed ~6 s)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter

    from gear_twin.io import topics as T
    from gear_twin.config.loader import load_config
    from gear_twin.nodes.diagnostics import values_dict
    from gear_twin.nodes.qos import status_qos
    from gear_twin.nodes.spin import make_executor
    from gear_twin.nodes.lte_estimator import LteEstimatorNode
    from gear_twin.nodes.motor_torque import MotorTorque
    from gear_twin.nodes.optimizer import Optimizer
    from gear_twin.nodes.recorder import Recorder
    from gear_twin.core.rig.scenario import scenario_parameters

    loads = [100.0, 300.0, 200.0]
    ov = scenario_parameters("sweep", load_config(), loads=loads, speeds_rpm=[5000.0],
                             schemes=["scheme4"], steps_per_mesh=16, collect_periods=10,
                             settle_periods=20)
    ov["recorder"].update(output=str(tmp_path / "bag"))
    for d in ov.values():
        d["use_sim_time"] = True
    # paced (a step takes about 0.5 s of wall time) so that the kill lands inside the step
    dyn_params = dict(ov["gear_dynamics"], drive_source="topic", real_time_factor=0.04)
    ros.executor.shutdown()
    ros.executor = make_executor(ros.context)
    classes = {"recorder": Recorder, "lte_estimator": LteEstimatorNode,
               "optimizer": Optimizer, "motor_torque": MotorTorque}
    nodes = {n: ros.add(c(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in ov[n].items()])) for n, c in classes.items()}
    dyn = start_node("gear_dynamics", dyn_params, log=tmp_path / "dyn1.log")
    procs.append(dyn)
    state = {"go": False}

    def on_status(msg):
        for st in msg.status:
            v = values_dict(st)
            if st.name == "gear_dynamics: mesh period" and \
                    abs(float(v.get("torque_Nm", 0)) - 300.0) < 1e-9 and \
                    int(v.get("period_index", 0)) >= 10:
                state["go"] = True

    ros.node("watcher").create_subscription(DiagnosticArray, T.DYNAMICS_STATUS, on_status,
                                            status_qos())
    opt = nodes["optimizer"]
    deadline = time.monotonic() + 40.0
    restarted = False
    while not opt.done.done() and time.monotonic() < deadline:
        ros.executor.spin_once(timeout_sec=0.01)
        if state["go"] and not restarted:
            restarted = True
            rows_at_kill = len(opt.rows)
            dyn.send_signal(signal.SIGKILL)
            dyn.wait(10)
            dyn = start_node("gear_dynamics", dyn_params, log=tmp_path / "dyn2.log")
            procs.append(dyn)
    assert restarted, "the 300 N m step was never reached"
    assert rows_at_kill == 1, "the kill did not land in the 300 N m step"
    assert opt.done.done(), f"the sweep did not complete; rows: {opt.rows}"
    rows = opt.rows
    assert [r["torque_Nm"] for r in rows] == loads
    assert not [r for r in rows if "error" in r], rows
    ref = {r["torque_Nm"]: r["rms_accel_hb_m_s2"] for r in rows}
    for r in rows:
        assert r["rms_accel_m_s2"] == pytest.approx(ref[r["torque_Nm"]], rel=0.1)


# --------------------------------------------------------------------------- start-up
def _startup_cases(tmp: Path, create: bool = True):
    notabag = tmp / "not-a-bag"
    fifo = tmp / "fifo.yaml"
    badyaml = tmp / "bad.yaml"
    if create:
        notabag.mkdir()
        (notabag / "file.txt").write_text("x")
        os.mkfifo(fifo)
        badyaml.write_text("gear_pair:\n  helix_angle_deg: 95\n")
    return [
        ("motor-negative-torque", "motor_torque", ["-p", "torque_Nm:=-5.0"], ["torque_Nm"],
         None),
        ("motor-string-torque", "motor_torque", ["-p", "torque_Nm:=abc"], ["torque_Nm"],
         None),
        ("motor-empty-override", "motor_torque", ["-p", "torque_Nm:="], ["torque_Nm"],
         None),
        ("motor-negative-program", "motor_torque",
         ["-p", "program_torques_Nm:=[-5.0]", "-p", "program_speeds_rpm:=[14.0]",
          "-p", "program_dwell_s:=[1.0]"], ["program_torques_Nm"],
         None),
        ("dynamics-unknown-scheme", "gear_dynamics", ["-p", "scheme:=schem1"],
         ["schem1", "did you mean 'scheme1'"], None),
        ("dynamics-bad-projection", "gear_dynamics", ["-p", "helix_projection:=paper"],
         ["helix_projection", "paper"], None),
        ("recorder-output-not-a-bag", "recorder",
         ["-p", f"output:={notabag}", "-p", "overwrite:=true"], ["not-a-bag'", "not a bag"],
         None),
        ("recorder-unknown-topic", "recorder", ["-p", "topics:=['/nope']"], ["'/nope'"],
         None),
        ("estimator-config-fifo", "lte_estimator", ["-p", f"config_file:={fifo}"],
         ["fifo.yaml'", "not a regular file"], None),
        ("estimator-config-bad", "lte_estimator", ["-p", f"config_file:={badyaml}"],
         ["gear_pair.helix_angle_deg = 95.0"], None),
        ("optimizer-zero-load", "optimizer", ["-p", "loads_Nm:=[0.0]"], ["loads_Nm"],
         None),
        ("optimizer-bad-mode", "optimizer", ["-p", "mode:=bogus"], ["mode", "bogus"],
         None),
    ]


#: how long a node started with a bad parameter may take to refuse it
STARTUP_LIMIT_S = 40.0


@pytest.fixture(scope="module")
def startup_results(tmp_path_factory):
    """Every bad start-up case as its own node process, all started together; each is
    given STARTUP_LIMIT_S to refuse (a node still running then has accepted the value).
    The wait ends as soon as the last one has exited, so the limit costs nothing when
    they refuse; 10 s was too short for twelve interpreters starting at once on two busy
    cores (a correct refusal reported as "still running")."""
    import subprocess
    import sys

    from reliability_helpers import node_env

    tmp = tmp_path_factory.mktemp("startup")
    cases = _startup_cases(tmp)
    running = {}
    for name, node, args, _e, _x in cases:
        log = open(tmp / f"{name}.log", "w")
        running[name] = subprocess.Popen(
            [sys.executable, "-m", f"gear_twin.nodes.{node}", "--ros-args", *args],
            stdout=subprocess.DEVNULL, stderr=log, env=node_env(), cwd=str(REPO_ROOT),
            stdin=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + STARTUP_LIMIT_S
    out = {}
    for name, p in running.items():
        try:
            rc = p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            stop_process(p, signal.SIGKILL, 5)
            rc = None
        out[name] = (rc, (tmp / f"{name}.log").read_text(errors="replace"))
    return out


def _startup_params():
    cases = _startup_cases(Path("/nonexistent"), create=False)
    return [pytest.param(name, expect, id=name, marks=[pytest.mark.xfail(
        strict=True, reason=f"open defect: {defect}")] if defect else [])
        for name, _n, _a, expect, defect in cases]


@pytest.mark.parametrize("name,expect", _startup_params())
def test_bad_startup_parameter_one_line(startup_results, name, expect):
    """A node started with a bad parameter value (``--ros-args -p``) exits with status 2
    and one error line ``<node>: error: ...`` naming the parameter and the value."""
    rc, err = startup_results[name]
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("[INFO]")]
    assert rc == 2, f"exit status {rc} (None: still running after {STARTUP_LIMIT_S:g} s)\n{err[-1500:]}"
    assert "Traceback" not in err, err
    assert len(lines) == 1 and ": error: " in lines[0], lines
    for e in expect:
        assert e in lines[0], (e, lines[0])
