"""Reliability, third pass: nothing executable or trusted from a writable place, full disks
that say so, every file input and numeric option bounded (docs/reliability.md, third pass).

Classes (each a test or a table here):

* security — a symlink planted at a cache writer's temporary / final name (the victim must
  stay intact), a cache file rewritten with the right key (refused by its seal), crafted
  grid / info arrays (refused), a planted ``stepkernel-*.so`` (its constructor must not run:
  marker file), planted / zero-byte numba ``.nbi`` indexes in a shared or private cache
  folder (the pickle must not run: marker file), a read-only home (numpy path, one note);
* data loss — a failed cache write (a folder at the path, a full tmpfs) leaves no temporary
  and says "disk full"; ``--recover`` reaches the run-up order tracking; a 0-byte MCAP;
* hangs and unclear messages — a FIFO / ``/dev/zero`` / a 2 GB sparse file as ``--trace``,
  ``--schemes-json`` or cache file; JSON nested 100 000 deep; NaN in JSON; a trace with two
  speed units; every numeric option of the issue bounded with the bound in the message;
  ``GEAR_TWIN_CACHE`` set to a file; negative list values (``--loads -5,5``).

CLI cases run the real dispatcher (``run_cli``, whose 60 s alarm is the hang detector of
the FIFO cases, not a speed bound) or a subprocess where the process matters (numba's
cache, a read-only home, the rig graph).
"""
from __future__ import annotations

import json
import os
import pickle
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from reliability_helpers import assert_one_line_error, copy_bag, run_cli, write_grating_bag

from gear_twin.core.contact.fe import cache
from gear_twin.errors import GearTwinError
from gear_twin.runtime import securefile

ENV = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "GEAR_TWIN_CACHE")}


def _arrays(n_roll=4, n_face=3, n_info=7, seed=0):
    rng = np.random.default_rng(seed)
    n = n_roll * n_face
    G = rng.normal(size=(n, n))
    return dict(G=G, G_next=0.5 * G, roll=np.linspace(0, 1, n_roll),
                face=np.linspace(0, 1, n_face), info=np.arange(float(n_info)))


def _listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# =========================================================================== security
def test_planted_symlinks_are_never_written_through(tmp_path):
    """S1: links planted at the old predictable temporary name (pid visible in ps) and at
    the final name point at a victim; the write must leave the victim byte-identical and
    the cache entry a regular file (exclusive temporary, rename replaces the link)."""
    victim = tmp_path / "victim.txt"
    victim.write_bytes(b"precious")
    folder = tmp_path / "shared"
    folder.mkdir()
    path = folder / "fe-gear0-0123456789abcdef.npz"
    for pid in range(os.getpid() - 2, os.getpid() + 3):
        (folder / f"{path.stem}.{pid}.tmp.npz").symlink_to(victim)
    path.symlink_to(victim)
    cache.write(path, "k", **_arrays())
    assert victim.read_bytes() == b"precious"
    assert path.is_file() and not path.is_symlink()
    assert cache.read(path, "k", 4, 3, 7)[0] == "ok"


def test_rewritten_file_with_the_right_key_is_refused(tmp_path):
    """S2: the key is a public repr; a file rewritten with it (other G, the old seal, or a
    recomputed plain sha256) must be 'corrupt' and never used."""
    path = tmp_path / "fe.npz"
    arr = _arrays()
    cache.write(path, "key", **arr)
    with np.load(path) as d:
        old_seal = str(d["seal"])
    for seal in (old_seal, "0" * 64, ""):
        forged = {**arr, "G": arr["G"] * 1.01}
        np.savez(path.with_suffix(".tmp.npz"), key=np.array("key"), seal=np.array(seal),
                 **forged)
        os.replace(path.with_suffix(".tmp.npz"), path)
        status, data, cause = cache.read(path, "key", 4, 3, 7)
        assert (status, data) == ("corrupt", None)
        assert "seal" in cause


@pytest.mark.parametrize("change, expect", [
    (dict(roll=np.zeros((2, 2))), "grid of shape"),
    (dict(face=np.zeros(5)), "grid of shape"),
    (dict(info=np.zeros((3, 3))), "info array"),
    (dict(info=np.zeros(2)), "info array"),
    (dict(G_next=np.zeros((5, 5))), "influence matrix"),
    (dict(info=np.array([np.nan] * 7)), "non-finite"),
])
def test_crafted_arrays_are_refused(tmp_path, change, expect):
    """T2: arrays of the wrong shape or non-finite — even sealed — are 'corrupt' with the
    cause (later code indexes them by the grid's sizes)."""
    path = tmp_path / "fe.npz"
    cache.write(path, "key", **{**_arrays(), **change})
    status, _, cause = cache.read(path, "key", 4, 3, 7)
    assert status == "corrupt" and expect in cause


def _cc() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


@pytest.mark.skipif(_cc() is None, reason="no C compiler to build the planted .so")
def test_planted_shared_object_is_never_loaded(tmp_path, monkeypatch):
    """S4: a stepkernel-*.so planted in the user cache with a constructor that writes a
    marker: the drive-line stepper no longer loads any .so (the C kernel was dropped), so
    the marker must not appear, and the stepper still steps (numba or numpy)."""
    marker = tmp_path / "MARKER"
    xdg = tmp_path / "xdg"
    (xdg / "gear_twin").mkdir(parents=True)
    src = tmp_path / "evil.c"
    src.write_text('#include <stdio.h>\n__attribute__((constructor)) static void f(void)'
                   f'{{FILE *h = fopen("{marker}", "w"); if (h) fclose(h);}}\n'
                   'void step_loop(void) {}\n')
    for tag in ("0000000000000000", "c04cbcf10679e7dd"):
        subprocess.run([_cc(), "-shared", "-fPIC", "-o",
                        str(xdg / "gear_twin" / f"stepkernel-{tag}.so"), str(src)], check=True)
    from gear_twin.config.loader import load_config
    from gear_twin.core.dynamics.driveline import DriveLineModel
    from gear_twin.core.dynamics.driveline_stepper import DriveLineStepper
    from gear_twin.core.dynamics.stiffness import synthetic_stiffness
    from gear_twin.core.dynamics import stepkernel
    monkeypatch.setenv("XDG_CACHE_HOME", str(xdg))
    monkeypatch.setattr(stepkernel, "_LIB", [])      # load the kernel afresh, here
    st = DriveLineStepper(DriveLineModel.from_config(load_config()),
                          synthetic_stiffness(48), 1 / 65536, torque_Nm=250.0)
    out = st.advance(np.full(64, 10.0), 250.0)
    assert np.isfinite(out["motor_speed_rad_s"]).all()
    assert not marker.exists()


class _Evil:
    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (os.mkdir, (self.marker,))


_STEP = ("from gear_twin.core.dynamics import stepkernel as k\nimport numpy as np\n"
         "P = np.zeros((2, 3, 3)); G = np.ones((2, 3, 1))\n"
         "S, s = k.step_loop(P, G, [0, 1], [1, 0], np.ones((2, 1)), np.zeros(3))\n"
         "import numba\nprint(k.compiled(), numba.config.CACHE_DIR, S.tolist())\n")


def _step(env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", _STEP], env=env, capture_output=True,
                          text=True, timeout=300)


def test_planted_numba_index_never_runs(tmp_path):
    """S5: numba unpickles its .nbi index when it loads a function. In one run: .nbi pickles
    planted at the exact names numba uses in a NUMBA_CACHE_DIR anyone can write (0777: that
    folder is not used), the same planted in the user's own private folder after it was
    sealed, and zero-byte .nbi there (the MANIFEST check deletes them before numba looks):
    the loop is recompiled, the marker must not appear, no traceback. The loop's
    result is the recurrence by hand: S = [[1,1,1],[1,1,1]] (P = 0, G = 1, u = 1)."""
    xdg = tmp_path / "xdg"
    env = {**ENV, "XDG_CACHE_HOME": str(xdg)}
    first = _step(env)
    assert first.returncode == 0, first.stderr
    private = xdg / "gear_twin" / "private" / "numba"
    assert first.stdout.split()[:2] == ["True", str(private)]
    assert stat.S_IMODE(os.stat(private).st_mode) == 0o700
    indexes = sorted(private.rglob("*.nbi"))
    assert indexes and (private / "MANIFEST").is_file()
    expected = "[[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]"

    shared = tmp_path / "shared"
    marker = tmp_path / "MARKER"
    for nbi in indexes:
        dst = shared / nbi.relative_to(private)
        dst.parent.mkdir(parents=True, exist_ok=True)
        dst.write_bytes(pickle.dumps(_Evil(marker)))
    os.chmod(shared, 0o777)
    indexes[0].write_bytes(pickle.dumps(_Evil(marker)))     # tampered in the private folder
    for nbi in indexes[1:]:
        nbi.write_bytes(b"")                               # broken (zero bytes)
    run = _step({**env, "NUMBA_CACHE_DIR": str(shared)})
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    assert str(private) in run.stdout and expected in run.stdout
    assert not marker.exists()
    assert all(p.stat().st_size > 0 for p in private.rglob("*.nbi"))   # rebuilt


def test_private_folder_of_someone_else_is_refused(tmp_path):
    """A kernel folder owned by another user is refused (root can chown; others skip);
    one's own folder with a wider mode is narrowed to 0700."""
    mine = tmp_path / "mine"
    mine.mkdir(mode=0o777)
    os.chmod(mine, 0o777)
    assert securefile.private_dir(mine) == mine
    assert stat.S_IMODE(os.stat(mine).st_mode) == 0o700
    link = tmp_path / "link"
    link.symlink_to(mine)
    with pytest.raises(GearTwinError, match="is a symlink"):
        securefile.private_dir(link)
    if os.getuid() != 0:
        pytest.skip("chown to another user needs root")
    other = tmp_path / "other"
    other.mkdir(mode=0o700)
    os.chown(other, 65534, 65534)
    with pytest.raises(GearTwinError, match="owned by uid 65534"):
        securefile.private_dir(other)


def test_unwritable_home_falls_back_to_numpy_with_one_note(tmp_path):
    """T1: no private folder can be made (HOME below a regular file: ENOTDIR even for root,
    who is not stopped by a read-only mode): `gear-twin ltca` runs the numpy path, prints
    its result and one note, no traceback."""
    blocker = tmp_path / "file"
    blocker.write_text("x")
    env = {**ENV, "HOME": str(blocker / "home")}
    env.pop("XDG_CACHE_HOME", None)
    out = subprocess.run([sys.executable, "-m", "gear_twin.cli", "ltca", "--torque", "250",
                          "--json"], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert "Traceback" not in out.stderr
    notes = [ln for ln in out.stderr.splitlines() if "numpy path used" in ln]
    assert len(notes) == 1
    assert json.loads(out.stdout)


# =========================================================================== data loss
def test_failed_cache_write_leaves_no_temporary(tmp_path):
    """L6: a folder at the cache file's path: the write fails (OSError) and leaves only
    what was there."""
    path = tmp_path / "fe.npz"
    path.mkdir()
    with pytest.raises(OSError):
        cache.write(path, "k", **_arrays())
    assert _listing(tmp_path) == ["fe.npz"]


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 64 KiB tmpfs (root only; skipped with the reason otherwise)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    yield mnt
    subprocess.run(["umount", str(mnt)], check=False)


def test_full_disk_cache_write_says_disk_full(small_tmpfs):
    """L6 on a full disk: ENOSPC named as a full disk in one line, no temporary left."""
    path = small_tmpfs / "fe.npz"
    with pytest.raises(OSError) as info:
        cache.write(path, "k", **_arrays(40, 20))      # 2 x 6.4 MB > 64 KiB
    line = securefile.disk_full_message(path, info.value)
    assert "disk full" in line and str(path) in line and "\n" not in line
    assert _listing(small_tmpfs) == []


@pytest.mark.ros
def test_run_up_rig_onto_a_full_disk_stops_and_counts_only_what_it_kept(tmp_path):
    """L3, L5: `rig --scenario run-up` onto a 1 MiB tmpfs (was: 0.61 of 10 s simulated in
    296 s, no disk-full line): the run stops (exit 1, a 600 s timeout is only the hang
    detector), the PROBLEM line says disk full and how many messages the complete chunks
    hold, the 'messages recorded' claim is at most that, and --recover reads them."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        bag = mnt / "ru"
        out = subprocess.run([sys.executable, "-m", "gear_twin.cli", "rig", "--scenario",
                              "run-up", "--out", str(bag), "--json"], env=ENV,
                             capture_output=True, text=True, timeout=600)
        assert out.returncode == 1, out.stderr[-2000:]
        res = json.loads(out.stdout)
        assert "disk full" in res["error"] and "--recover" in res["error"], res["error"]
        kept = int(res["error"].split("the ")[-1].split(" messages")[0])
        assert 0 < sum(res["recorded"].values()) <= kept
        from gear_twin.analysis.order_tracking import read_runup
        ch, _ = read_runup(bag, recover=True)
        assert ch["time_s"].size > 0
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def _runup_bag(path: Path, blocks: int = 12) -> Path:
    from gear_twin.core.rig.driveline_plant import RUNUP_CHANNELS
    from gear_twin.io.bag.messages import joint_state
    from gear_twin.io.bag.writer import BagWriter
    from gear_twin.io.topics import RUNUP
    w = BagWriter(path)
    w.add_topic(RUNUP, "sensor_msgs/msg/JointState")
    for b in range(blocks):
        rows = np.full((50, len(RUNUP_CHANNELS)), float(b))
        w.write_message(RUNUP, (b + 1) * 10**8, joint_state((b + 1) * 10**8,
                                                            RUNUP_CHANNELS, rows.ravel()))
        w.flush()
    w.close()
    return path


def test_recover_reaches_the_run_up_order_tracking(tmp_path):
    """L4: an unfinished run-up bag (cut like a SIGKILL) is read by the order tracking
    with recover (it re-read the path strictly and refused with its own hint); without
    recover the one 'use --recover' line. Every recovered block is there, in order."""
    from gear_twin.analysis.order_tracking import read_runup
    from gear_twin.errors import DataError
    bag = copy_bag(_runup_bag(tmp_path / "full"), tmp_path / "cut", keep_fraction=0.5)
    with pytest.raises(DataError, match="--recover"):
        read_runup(bag)
    ch, _ = read_runup(bag, recover=True)
    t = ch["time_s"]
    n = t.size // 50
    assert 1 <= n < 12 and t.size == 50 * n
    assert np.array_equal(t, np.repeat(np.arange(float(n)), 50))


def test_compare_takes_recover_like_analyze(tmp_path):
    """L4 for the other bag reader: `compare` of a cut bag names --recover, and with
    --recover compares its complete chunks (same bag both sides: difference 0 exactly; the
    mesh order is the 3" written into the bag, to 1e-9" of round-off)."""
    full = write_grating_bag(tmp_path / "full", n=20000, chunk_size=1 << 14)
    cut = copy_bag(full, tmp_path / "cut", keep_fraction=0.7)
    assert_one_line_error(run_cli(["compare", str(cut), str(cut)]), "--recover")
    out = run_cli(["compare", "--recover", str(cut), str(cut), "--json"])
    assert out.rc == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["difference"]["ptp_arcsec"] == 0.0
    mesh1 = next(o for o in res["orders"] if o["name"] == "mesh x1")
    assert mesh1["measured_arcsec"] == pytest.approx(3.0, abs=1e-9)   # the bag's 3" LTE


def test_empty_mcap_says_nothing_was_written(tmp_path):
    """U7: a 0-byte MCAP after an early kill: our one line, not the reader library's."""
    bag = tmp_path / "early"
    bag.mkdir()
    (bag / "early_0.mcap").write_bytes(b"")
    for argv in (["analyze", str(bag)], ["analyze", "--recover", str(bag)],
                 ["analyze", str(bag / "early_0.mcap")]):
        assert_one_line_error(run_cli(argv), "holds no complete chunk", "empty")


# =========================================================================== file inputs
@pytest.fixture
def fifo(tmp_path):
    p = tmp_path / "pipe"
    os.mkfifo(p)
    return p


def test_fifo_inputs_do_not_block(fifo, tmp_path):
    """H1: a FIFO nobody writes, as --trace, --schemes-json and as the FE cache file: one
    line naming it a FIFO (a blocked open would be ended by run_cli's 60 s alarm)."""
    assert_one_line_error(run_cli(["duty-cycle", "--trace", str(fifo), "--stiffness",
                                   "synthetic"], timeout_s=60), "--trace", "FIFO")
    assert_one_line_error(run_cli(["uncertainty", "--schemes-json", str(fifo)],
                                  timeout_s=60), "--schemes-json", "FIFO")
    path = tmp_path / "fe.npz"
    os.mkfifo(path)
    status, _, cause = cache.read(path, "k", 4, 3, 7)
    assert status == "corrupt" and "FIFO" in cause


def test_device_and_huge_inputs_are_refused_before_reading(tmp_path):
    """H4: /dev/zero and a 2 GB (sparse) file: refused by kind / size before any byte is
    parsed."""
    huge = tmp_path / "huge.csv"
    with open(huge, "wb") as fh:
        fh.truncate(2 << 30)
    for opt, cmd in (("--trace", ["duty-cycle", "--stiffness", "synthetic"]),
                     ("--schemes-json", ["uncertainty"])):
        assert_one_line_error(run_cli([*cmd, opt, "/dev/zero"]), opt, "a device")
        assert_one_line_error(run_cli([*cmd, opt, str(huge)]), opt, "2,147,483,648 bytes",
                              "bytes allowed")


@pytest.mark.parametrize("text, expect", [
    ("[" * 100_000 + "]" * 100_000, "nested 100000 deep, at most 64"),
    ('{"table3": [{"a": NaN}]}', "holds NaN"),
    ('{"table3": [{"a": -Infinity}]}', "holds -Infinity"),
    ('{"table3": [{"a": 1e999}]}', "is not finite"),
    ('{"table3": [{"a": "[[[[" }]}', "has no table3 rows"),
])
def test_schemes_json_nesting_and_non_finite_numbers(tmp_path, text, expect):
    """T3, U5: nesting is counted before parsing (brackets inside strings do not count),
    NaN / Infinity / overflowing numbers are refused, one line naming --schemes-json."""
    p = tmp_path / "s.json"
    p.write_text(text)
    out = run_cli(["uncertainty", "--schemes-json", str(p)])
    if expect == "has no table3 rows":      # a valid document (the string is not nesting)
        assert "nested" not in out.stderr
        return
    assert_one_line_error(out, "--schemes-json", expect)


def test_trace_with_two_speed_units_is_ambiguous(tmp_path):
    """W2: km/h and m/s columns both present: refused, naming both (it used km/h)."""
    p = tmp_path / "t.csv"
    p.write_text("time_s,speed_km_h,speed_m_s\n0,0,0\n1,36,10\n2,36,10\n")
    assert_one_line_error(run_cli(["duty-cycle", "--trace", str(p), "--stiffness",
                                   "synthetic"]),
                          "speed_km_h and speed_m_s", "ambiguous")


def test_cache_variable_set_to_a_file(tmp_path, monkeypatch):
    """U3: GEAR_TWIN_CACHE names a file: one line naming the variable."""
    f = tmp_path / "f"
    f.write_text("x")
    monkeypatch.setenv("GEAR_TWIN_CACHE", str(f))
    assert_one_line_error(run_cli(["fe-compliance"]), "GEAR_TWIN_CACHE", "not a folder")
    assert_one_line_error(run_cli(["fe-compliance", "--cache", str(f)]), "--cache",
                          "not a folder")


def test_refine_build_has_its_own_file(tmp_path):
    """H5: a --refine build is stored under its own name (it replaced the normal one)."""
    a = cache.cache_path(tmp_path, 0, "id")
    assert cache.cache_path(tmp_path, 0, "id", 1.0) == a
    b = cache.cache_path(tmp_path, 0, "id", 1.4)
    assert a != b and b.name.endswith("-r1.4.npz")


# =========================================================================== option bounds
BOUNDS = [
    (["fe-compliance", "--refine", "100"], ["--refine 100", "[0.5, 2]"]),
    (["fe-compliance", "--refine", "1e300"], ["--refine 1e+300", "[0.5, 2]"]),
    (["fe-compliance", "--refine", "5"], ["--refine 5", "[0.5, 2]"]),
    (["fe-compliance", "--refine", "inf"], ["--refine inf", "[0.5, 2]"]),
    (["fe-compliance", "--refine", "1e-9"], ["--refine 1e-09", "[0.5, 2]"]),
    (["run-up", "--loads", "1:10000:1", "--speeds", "100000"],
     ["--loads x --speeds", "1,000,000,000 run-up points", "at most 1,000,000"]),
    (["run-up", "--speed-max-rpm", "1e300"], ["--speed-max-rpm 1e+300", "[1, 100000] rpm"]),
    (["run-up", "--speed-min-rpm", "1e-300"], ["--speed-min-rpm 1e-300", "[1, 100000] rpm"]),
    (["run-up", "--speed-min-rpm", "nan"], ["--speed-min-rpm nan", "[1, 100000] rpm"]),
    (["modes", "--k-mesh", "1e300"], ["--k-mesh 1e+300", "[100000, 1e+12] N/m"]),
    (["modes", "--k-mesh", "-5"], ["--k-mesh -5", "[100000, 1e+12] N/m"]),
    (["run-up", "--loads", "-5,5"], ["--loads value -5", "positive"]),
    (["dynamics", "--torque", "-5", "--stiffness", "synthetic"], ["--torque", "-5"]),
]


@pytest.mark.parametrize("argv, expect", BOUNDS, ids=[" ".join(a) for a, _ in BOUNDS])
def test_numeric_options_are_bounded(argv, expect):
    """H2, H3, W1, W3, U4, U6: each refused where it is parsed, one line naming the option,
    the value and the bound (a negative value is a value, not 'expected one argument')."""
    assert_one_line_error(run_cli(argv), *expect)


def test_k_mesh_at_its_bound_gives_every_mode():
    """W3: at the upper bound of --k-mesh all 11 elastic modes are printed (1e300: 1)."""
    out = run_cli(["modes", "--k-mesh", "1e12", "--json"])
    assert out.rc == 0, out.stderr
    assert len(json.loads(out.stdout)["modes"]) == 11


def test_synthetic_stiffness_error_names_the_load_and_option():
    """U1: the synthetic TVMS goes negative at small loads with tip relief: the line names
    the load and --stiffness synthetic, not an internal repr (np.float64(...))."""
    line = assert_one_line_error(run_cli(["duty-cycle", "--stiffness", "synthetic"]),
                                 "torque_Nm = ", "--stiffness synthetic")
    assert "np.float64" not in line


def test_fe_build_memory_estimate_covers_the_refinement(tmp_path, monkeypatch):
    """H2: the FE build sizes its factorisation from the meshed tetrahedra (refine
    included) before factorising; beyond the limit one line naming the refine and the
    tetrahedra, and no cache file."""
    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text("fe_mesh: {flank_size_modules: 1.2, body_size_modules: 4.0, "
                        "layer_size_modules: 4.0, grid_roll: 4, grid_face: 6, "
                        "segment_teeth: 3}\n")
    monkeypatch.setenv("GEAR_TWIN_MAX_MEMORY_MB", "1")
    out = run_cli(["fe-compliance", "--build", "--refine", "1.5", "--config", str(cfg_file),
                   "--cache", str(tmp_path / "c")])
    assert_one_line_error(out, "FE model of gear 0 (refine 1.5:", "tetrahedra)",
                          "GEAR_TWIN_MAX_MEMORY_MB")
    assert not list((tmp_path / "c").glob("*.npz")) if (tmp_path / "c").exists() else True


def test_compliance_disk_cache_is_sealed_and_never_follows_links(tmp_path):
    """S1/S2 for the tooth-compliance disk cache: a file rewritten with scaled C (the same
    array names) is not used — the build equals a fresh one exactly — and a link planted at
    the old pid-named temporary leaves its victim intact."""
    from gear_twin.config.loader import load_config
    from gear_twin.core.contact import compliance as cm
    from gear_twin.core.geometry import GearGeometry
    geo = GearGeometry.from_config(load_config())
    fresh = cm.build_compliance(geo, 16, 12)
    victim = tmp_path / "victim"
    victim.write_bytes(b"precious")
    path = cm._disk_path(cm._cache_key(geo, 16, 12, cm.ComplianceOptions()), str(tmp_path))
    (tmp_path / f"{path.stem}.{os.getpid()}.tmp.npz").symlink_to(victim)
    cm.build_compliance(geo, 16, 12, disk_cache=str(tmp_path))
    assert victim.read_bytes() == b"precious" and path.is_file()
    with np.load(path) as d:
        forged = {k: d[k] for k in d.files}
    forged["C"] = forged["C"] * 1.01
    np.savez(path.with_suffix(".x.npz"), **forged)
    os.replace(path.with_suffix(".x.npz"), path)
    cm.clear_cache()
    again = cm.build_compliance(geo, 16, 12, disk_cache=str(tmp_path))
    assert np.array_equal(again.C, fresh.C)


def test_csv_export_never_writes_through_a_planted_link(tmp_path):
    """S1 for the CSV / file outputs (``io.bag.ownership.write_atomically``): links at the
    old pid-named temporary are not followed; the output is a regular 0644 file."""
    from gear_twin.io.bag.ownership import write_atomically
    victim = tmp_path / "victim"
    victim.write_bytes(b"precious")
    out = tmp_path / "out.csv"
    (tmp_path / f".{out.name}.{os.getpid()}.tmp").symlink_to(victim)
    write_atomically(out, lambda fh: fh.write("a,b\n1,2\n"))
    assert victim.read_bytes() == b"precious"
    assert out.read_text() == "a,b\n1,2\n" and stat.S_IMODE(out.stat().st_mode) == 0o644


@pytest.mark.parametrize("flushed_first", [False, True], ids=["no-flush", "after-a-flush"])
def test_a_full_disk_counts_what_the_complete_chunks_hold(tmp_path, monkeypatch,
                                                          flushed_first):
    """The disk fills before the recorder's first flush (a fast run onto a small disk:
    the run-up above once claimed 0 messages recorded while its complete chunks held
    some): chunks completed by their size count. close() returns per topic exactly what
    the complete chunks' message indexes list (> 0, never more than was written), the
    error line gives the same total, and recover reads at least that many back (the
    chunk whose indexes the full disk cut off too)."""
    import errno

    from gear_twin.io import topics as T
    from gear_twin.io.bag.mcap_stream import McapStream
    from gear_twin.io.bag.messages import joint_state
    from gear_twin.io.bag.reader import bag_counts
    from gear_twin.io.bag.recover import recover
    from gear_twin.io.bag.writer import BagWriteError, BagWriter

    w = BagWriter(tmp_path / "b", engine="lean", chunk_size=4096)
    w.add_topic(T.GRATINGS, T.TOPIC_TYPES[T.GRATINGS])
    w.add_topic(T.TRUTH, T.TOPIC_TYPES[T.TRUTH])
    msg = joint_state(1, T.GRATING_NAMES, position=(0.0, 0.0))
    if flushed_first:
        w.write_message(T.GRATINGS, 0, msg)
        w.flush()
    real, written = McapStream._write, {"n": 0}

    def write(self, data):                      # the disk holds ~40 KB more
        written["n"] += len(data)
        if written["n"] > 40_000:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(self, data)

    monkeypatch.setattr(McapStream, "_write", write)
    sent = 0
    with pytest.raises(BagWriteError) as err:
        for i in range(1, 100_000):
            w.write_message(T.GRATINGS if i % 3 else T.TRUTH, i, msg)
            sent += 1
    counts = w.close()
    monkeypatch.undo()
    kept = err.value.recoverable
    assert kept > 0 and sum(counts.values()) == kept <= sent + flushed_first
    assert f"the {kept} messages of its complete chunks" in str(err.value)
    got = bag_counts(recover(tmp_path / "b", tmp_path / "r")["bag"])
    assert all(got.get(t, 0) >= n for t, n in counts.items()), (got, counts)
