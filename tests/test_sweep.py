"""Design sweeps: equal to separate runs on 1 and 2 devices, resumable, failures recorded, files round-trip.

The case latches within 1.2 s (lock angles 0.1 pi, 0.2 pi; impulse window 0.2 s) so that every
index exists for most designs while the runs stay short.

Within one compiled program the designs of a batch are independent and results are bitwise
reproducible (test_designs_do_not_interact_in_a_batch). Across programs (batched vs unbatched,
other batch sizes, other device counts) XLA sums in other orders, so results agree to round-off
as amplified by the dynamics:
- latch and stabilization times agree to 1e-10 everywhere;
- with ideal joints, F_max and the impulse sum are a peak and an integral of Lagrange multipliers,
  whose round-off error is scaled by the conditioning of the index-3 iteration matrix, and the lock
  torque peaks at the latch impact: MULTIPLIER_RTOL (measured: F_max 2e-7, impulse 1.4e-10, lock
  torque 1.4e-10 flexible, 1e-11 rigid);
- with clearance joints the impact peaks (F_max, impulse, lock torque) are chaotic: a relative
  change of 1e-14 in K moves F_max by ~1e-4 (test_peaks_are_roundoff_sensitive), and the adaptive
  Newton stop (``newton_stop_tol``) turns round-off into differences of up to ~1e-10 m where it flips a
  step's iteration count. No fixed tolerance holds: batched against separate runs, F_max differed by
  6.1e-3 for one design and by 2.5e-2 for another under XLA's other CPU code generator (the new fusion
  emitters against the classic ones that tests/conftest.py selects). These indices are compared within
  three times their round-off spread instead: the range over runs with K scaled by 1 + O(1e-14)
  (``helpers.roundoff_spread``, one sweep per system, module-scoped). Measured, batched against separate
  runs under both code generators: the largest error is 1.6 spreads (F_max of design 1, 1.2e-3 against a
  spread of 7.9e-4), the others 0-0.8 spreads.
"""

import csv
import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_within_roundoff, roundoff_spread, separate_runs

import jaxarray as ja
from jaxarray.cli import main
from jaxarray.design import design_grid
from jaxarray.indices import INDEX_NAMES
from jaxarray.results import load_sweep
from jaxarray.sweeps import SweepMismatchError, batched_fields, expand, sweep

ROOT = Path(__file__).parent.parent
PARAMS = ja.Params(lock_angle=(0.1 * math.pi, 0.2 * math.pi), impulse_window=0.2)
DESIGNS = design_grid((0.3, 0.5), (1.5 * math.pi, 2.5 * math.pi), (2, 2))
CONFIGS = {s: ja.Config(system=s, t_end=1.2) for s in ("rigid", "flexible")}
IDEAL = {s: ja.Config(system=s, joints="ideal", t_end=1.2) for s in ("rigid", "flexible")}
CHAOS_RTOL = 2e-3
MULTIPLIER_RTOL = 1e-6
SMOOTH = ("latch_time", "stabilization_time")
CLI_CASE = ["--grid", "2x2", "--stiffness-range", "0.3", "0.5", "--preload-range", "1.5pi", "2.5pi",
            "--t-end", "1.2", "--set", "lock_angle=0.1pi,0.2pi", "--set", "impulse_window=0.2",
            "--chunk-size", "2", "--no-series", "--quiet"]

_WORKER = textwrap.dedent("""
    import os, sys
    os.environ["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=2"
    import jax, math, numpy as np
    jax.config.update("jax_compilation_cache_dir", sys.argv[2])
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    import jaxarray as ja
    from jaxarray.design import design_grid
    from jaxarray.sweeps import sweep
    assert len(jax.devices()) == 2
    params = ja.Params(lock_angle=(0.1 * math.pi, 0.2 * math.pi), impulse_window=0.2)
    designs = design_grid((0.3, 0.5), (1.5 * math.pi, 2.5 * math.pi), (2, 2))
    out = {}
    t_end = float(sys.argv[5]) if len(sys.argv) > 5 else 1.2
    for system in sys.argv[3].split(","):
        for joints in sys.argv[4].split(","):
            config = ja.Config(system=system, joints=joints, t_end=t_end)
            r = sweep(params, designs, config, chunk_size=4, progress=False)
            assert r.meta["n_devices"] == 2
            for k, v in r.indices.items():
                out[f"{system}_{joints}_{k}"] = v
            out[f"{system}_{joints}_status"] = r.status
    np.savez(sys.argv[1], **out)
""")


def _cache_dir() -> str:
    return os.environ.get("JAXARRAY_TEST_CACHE", str(ROOT / ".jax_cache"))


@pytest.fixture(scope="module")
def two_devices(tmp_path_factory):
    """Indices of one system from a sweep sharded over 2 forced host devices (a subprocess per system)."""
    done: dict[str, dict] = {}

    def run(system: str, joints: str) -> dict:
        key = f"{system}_{joints}"
        if key not in done:
            path = tmp_path_factory.mktemp("two") / f"{key}.npz"
            proc = subprocess.run([sys.executable, "-c", _WORKER, str(path), _cache_dir(), system, joints],
                                  capture_output=True, text=True, timeout=900)
            assert proc.returncode == 0, proc.stderr[-3000:]
            with np.load(path) as data:
                done[key] = {k: data[k] for k in data.files}
        return done[key]

    return run


@pytest.fixture(scope="module")
def rigid_sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("rigid") / "sweep"
    return out, sweep(PARAMS, DESIGNS, CONFIGS["rigid"], out=out, chunk_size=2, progress=False, grid_shape=(2, 2))


def _assert_same(a: np.ndarray, b: np.ndarray, rtol: float = 1e-10, name: str = ""):
    assert np.array_equal(np.isnan(a), np.isnan(b)), name
    ok = ~np.isnan(a)
    np.testing.assert_allclose(a[ok], b[ok], rtol=rtol, atol=1e-12, err_msg=name)


@pytest.fixture(scope="module")
def spread():
    """system -> the round-off spread of each index over DESIGNS with clearance joints (chunks of 2, the
    program of ``rigid_sweep``)."""
    done: dict[str, dict] = {}

    def get(system: str) -> dict:
        if system not in done:
            done[system] = roundoff_spread(PARAMS, DESIGNS, CONFIGS[system], chunk_size=2)
        return done[system]

    return get


def _assert_indices(a: dict, b: dict, joints: str, rows=slice(None), spread: dict | None = None):
    """Indices of the same designs from two programs: the smooth times to 1e-10, ideal joints to
    MULTIPLIER_RTOL, the chaotic clearance-joint peaks and integrals within their round-off ``spread``."""
    for name in INDEX_NAMES:
        x, y = np.asarray(a[name])[rows], np.asarray(b[name])[rows]
        if name in SMOOTH:
            _assert_same(x, y, rtol=1e-10, name=name)
        elif joints == "ideal":
            _assert_same(x, y, rtol=MULTIPLIER_RTOL, name=name)
        else:
            assert_within_roundoff(x, y, np.asarray(spread[name])[rows], name=name)


def test_grid_order_and_expand():
    d = design_grid((0.1, 0.5), (0.5 * math.pi, 2.5 * math.pi), (3, 2))
    np.testing.assert_allclose(d.stiffness, [0.1, 0.1, 0.3, 0.3, 0.5, 0.5])
    np.testing.assert_allclose(d.residual_preload / math.pi, [0.5, 2.5] * 3)
    d2, p2 = expand(d, ja.Params(), "friction", [0.0, 0.2])
    assert d2.stiffness.shape == (12,) and batched_fields(p2, 12) == ["friction"]
    np.testing.assert_allclose(d2.stiffness[:4], [0.1, 0.1, 0.1, 0.1])
    np.testing.assert_allclose(p2.friction[:4], [0.0, 0.2, 0.0, 0.2])


def test_invalid_input_is_rejected_before_compiling(tmp_path):
    with pytest.raises(ja.InvalidParameterError, match="friction"):
        sweep(PARAMS.replace(friction=np.array([0.1, -1.0, 0.1, 0.1])), DESIGNS, CONFIGS["rigid"])
    with pytest.raises(ja.InvalidParameterError, match="3 per-design values"):
        sweep(PARAMS.replace(friction=np.array([0.1, 0.1, 0.1])), DESIGNS, CONFIGS["rigid"])
    with pytest.raises(ja.InvalidParameterError, match="stiffness"):
        sweep(PARAMS, ja.Design(np.array([0.1, -0.2]), np.array([1.0, 1.0])), CONFIGS["rigid"])
    with pytest.raises(ja.InvalidParameterError, match="grid_shape"):
        sweep(PARAMS, DESIGNS, CONFIGS["rigid"], grid_shape=(3, 3))


def test_sweep_equals_separate_simulate_calls(rigid_sweep, spread):
    _, result = rigid_sweep
    separate = separate_runs(PARAMS, DESIGNS, CONFIGS["rigid"])
    _assert_indices(result.indices, separate, "clearance", spread=spread("rigid"))
    assert np.isfinite(result.indices["latch_time"]).sum() >= 3  # the case exercises real indices


#: The flexible two-device cases (~4 min of CPU with the separate runs) run with ``-m slow``.
SYSTEMS = ["rigid", pytest.param("flexible", marks=pytest.mark.slow)]


@pytest.mark.slow  # ~60 s; the default suite keeps the rigid clearance two-device case below
@pytest.mark.parametrize("system", ["rigid", "flexible"])
def test_ideal_joint_sweep_equals_separate_runs_and_two_devices(two_devices, system):
    one = sweep(PARAMS, DESIGNS, IDEAL[system], chunk_size=4, progress=False)
    assert np.isfinite(one.indices["max_contact_force"]).all()
    _assert_indices(one.indices, separate_runs(PARAMS, DESIGNS, IDEAL[system]), "ideal")
    res = two_devices(system, "ideal")
    two = {name: res[f"{system}_ideal_{name}"] for name in INDEX_NAMES}
    _assert_indices(two, one.indices, "ideal")
    np.testing.assert_array_equal(res[f"{system}_ideal_status"], one.status)


@pytest.mark.parametrize("system", SYSTEMS)
def test_clearance_sweep_on_two_devices_matches_one(two_devices, rigid_sweep, spread, system):
    """The flexible case also guards against the batched-LAPACK deadlock on several host devices (the rigid
    one runs a batched LU on two devices too, but the deadlock was seen with the flexible system)."""
    one = rigid_sweep[1] if system == "rigid" else sweep(PARAMS, DESIGNS, CONFIGS["flexible"], chunk_size=4,
                                                           progress=False)
    res = two_devices(system, "clearance")
    two = {name: res[f"{system}_clearance_{name}"] for name in INDEX_NAMES}
    _assert_indices(two, one.indices, "clearance", spread=spread(system))
    np.testing.assert_array_equal(res[f"{system}_clearance_status"], one.status)


def test_a_short_flexible_sweep_on_two_devices_finishes(tmp_path):
    """The cheap default guard against the batched-LAPACK deadlock on several host devices (seen with the
    flexible system; README, Sweeps): 4 flexible clearance designs over 2 devices, 0.05 s, in a subprocess
    that must finish within the timeout. The full comparison with one device is the -m slow case above."""
    path = tmp_path / "two.npz"
    proc = subprocess.run([sys.executable, "-c", _WORKER, str(path), _cache_dir(), "flexible", "clearance", "0.05"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    with np.load(path) as data:
        assert np.all(data["flexible_clearance_status"] & 1 == 0)  # no design failed
        assert np.all(np.isfinite(data["flexible_clearance_max_contact_force"]))


@pytest.mark.parametrize("joints", ["clearance", "ideal"])
def test_peaks_are_roundoff_sensitive(joints):
    """Why CHAOS_RTOL and MULTIPLIER_RTOL: relative changes of K of 1e-14-3e-14 move F_max far above 1e-10 (the
    largest of four: the change of one perturbation alone can be small, 1.15e-10 for 1e-14 with ideal joints under
    XLA's default code generator). Measured, classic / default generator: ideal joints 1.2e-8-4.4e-8 /
    1.2e-10-1.4e-8, clearance joints 9.5e-5-4.5e-4 under both."""
    config = CONFIGS["rigid"] if joints == "clearance" else IDEAL["rigid"]
    bound = CHAOS_RTOL if joints == "clearance" else MULTIPLIER_RTOL
    f = [float(ja.compute_indices(ja.simulate(PARAMS, ja.Design(0.3 * (1 + e), 1.5 * math.pi), config),
                                  PARAMS).max_contact_force) for e in (0.0, 1e-14, -1e-14, 2e-14, 3e-14)]
    largest = max(abs(x / f[0] - 1) for x in f[1:])
    assert 1e-9 < largest < bound, largest


def test_designs_do_not_interact_in_a_batch(rigid_sweep):
    """The same program on the designs in reverse order gives bitwise the same per-design results."""
    rev = ja.Design(DESIGNS.stiffness[::-1].copy(), DESIGNS.residual_preload[::-1].copy())
    back = sweep(PARAMS, rev, CONFIGS["rigid"], chunk_size=2, progress=False)
    for name in INDEX_NAMES:
        _assert_same(back.indices[name][::-1], rigid_sweep[1].indices[name], rtol=0)


def test_interrupted_sweep_resumes_without_loss_or_duplication(tmp_path, rigid_sweep):
    out = tmp_path / "sweep"

    def stop_after_first(k, n):
        if k == 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(PARAMS, DESIGNS, CONFIGS["rigid"], out=out, chunk_size=2, progress=False, on_chunk=stop_after_first)
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["chunk_00000.npz"]
    assert not (out / "results.npz").exists()

    computed = []
    resumed = sweep(PARAMS, DESIGNS, CONFIGS["rigid"], out=out, resume=True, progress=False,
                    on_chunk=lambda k, n: computed.append(k))
    assert computed == [1]
    full = rigid_sweep[1]
    assert len(resumed) == 4
    for name in INDEX_NAMES:
        _assert_same(resumed.indices[name], full.indices[name], rtol=0)  # the same program: bitwise
    np.testing.assert_array_equal(resumed.designs["stiffness"], DESIGNS.stiffness)
    assert len(load_sweep(out)) == 4


def test_a_folder_holding_another_sweep_is_refused(rigid_sweep):
    out, _ = rigid_sweep
    with pytest.raises(SweepMismatchError, match="already holds a sweep"):
        sweep(PARAMS, DESIGNS, CONFIGS["rigid"], out=out, chunk_size=2, progress=False)
    with pytest.raises(SweepMismatchError, match="different sweep"):
        sweep(PARAMS.replace(friction=0.2), DESIGNS, CONFIGS["rigid"], out=out, resume=True, progress=False)


def test_a_failed_design_is_recorded_and_the_others_kept(rigid_sweep, spread):
    """friction = 50 makes Newton fail within milliseconds; the other designs are unaffected."""
    friction = np.array([0.1, 50.0, 0.1, 0.1])
    r = sweep(PARAMS.replace(friction=friction), DESIGNS, CONFIGS["rigid"], chunk_size=4, progress=False)
    assert r.failed.tolist() == [False, True, False, False]
    assert 0 < r.failure_time[1] < 0.1 and np.isnan(r.failure_time[[0, 2, 3]]).all()
    assert all(np.isnan(r.indices[name][1]) for name in INDEX_NAMES)
    _assert_indices(r.indices, rigid_sweep[1].indices, "clearance", rows=[0, 2, 3], spread=spread("rigid"))
    assert "diverged" in r.rows()[1]["status_text"]


def test_results_file_and_csv_round_trip(rigid_sweep):
    out, result = rigid_sweep
    back = load_sweep(out / "results.npz")
    for name in INDEX_NAMES:
        _assert_same(back.indices[name], result.indices[name], rtol=0)
    np.testing.assert_array_equal(back.status, result.status)
    np.testing.assert_array_equal(back.designs["residual_preload"], DESIGNS.residual_preload)
    assert back.config == CONFIGS["rigid"] and back.grid_shape == (2, 2)
    assert back.params.as_dict() == PARAMS.as_dict()
    with np.load(out / "results.npz") as data:
        meta = json.loads(str(data["meta"]))
    assert meta["version"] == ja.__version__ and meta["units"]["max_contact_force"] == "N"
    with open(out / "indices.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4
    for row, f in zip(rows, result.indices["max_contact_force"], strict=True):
        assert float(row["max_contact_force [N]"]) == pytest.approx(f, rel=1e-15)


def test_cli_sweep_then_plot(tmp_path, rigid_sweep, capsys):
    out = tmp_path / "cli"
    assert main(["sweep", "--system", "rigid", *CLI_CASE, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "4 designs" in text and "results.npz" in text
    back = load_sweep(out)
    for name in INDEX_NAMES:
        _assert_same(back.indices[name], rigid_sweep[1].indices[name], rtol=0)
    assert main(["plot", str(out)]) == 0
    figures = {p.name for p in (out / "figures").iterdir()}
    assert {"surfaces.png", "surface_latch_time.png", "surface_max_contact_force.png"} <= figures
    assert main(["sweep", "--system", "rigid", *CLI_CASE, "--out", str(out)]) == 2
    assert "already holds a sweep" in capsys.readouterr().err


def test_cli_sweep_rejects_bad_options(tmp_path, capsys, monkeypatch):
    assert main(["sweep", "--grid", "5by5", "--out", str(tmp_path / "a")]) == 2
    assert "grid" in capsys.readouterr().err
    assert main(["sweep", "--vary", "nonsense=1,2", "--out", str(tmp_path / "b")]) == 2
    assert "unknown parameter" in capsys.readouterr().err
    assert main(["sweep", "--vary", "friction=pi,0", "--out", str(tmp_path / "b")]) == 2  # as --set: pi for angles
    assert "friction = 'pi' is not a number (multiples of pi are for angle fields only)" in capsys.readouterr().err
    assert main(["sweep", "--stiffness-range", "0.1", "-1", "--out", str(tmp_path / "c")]) == 2
    assert main(["sweep", "--cpu-devices", "0", "--out", str(tmp_path / "d")]) == 2
    assert "--cpu-devices" in capsys.readouterr().err
    flags = os.environ.get("XLA_FLAGS", "")
    monkeypatch.setenv("XLA_FLAGS", f"{flags} --xla_force_host_platform_device_count=3")
    assert main(["sweep", "--cpu-devices", "2", "--out", str(tmp_path / "e")]) == 2
    assert "give one of them" in capsys.readouterr().err
    monkeypatch.setenv("XLA_FLAGS", flags)
    import jax

    jax.devices()  # the backends are up (one CPU device): too late to split the CPU in this process
    small = ["--grid", "2x2", "--t-end", "0.01"]
    assert main(["sweep", "--cpu-devices", "7", *small, "--out", str(tmp_path / "f")]) == 2
    assert "already runs with" in capsys.readouterr().err
    assert not any((tmp_path / x).exists() for x in "adef")


def test_ctrl_c_stops_the_cli_cleanly_and_resume_finishes(tmp_path, rigid_sweep, spread):
    out = tmp_path / "sigint"
    # A shell starting the suite in the background ignores SIGINT, and children inherit that; a user's
    # terminal delivers it, so the child restores Python's handler first.
    # At most 2 usable cores, so that the default device count (one per core) leaves several chunks to interrupt.
    args = [sys.executable, "-c", "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
            "import os; hasattr(os, 'sched_setaffinity') and "
            "os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:2]); "
            "import sys, jax; jax.config.update('jax_compilation_cache_dir', sys.argv[1]); "
            "jax.config.update('jax_persistent_cache_min_compile_time_secs', 1.0); from jaxarray.cli import main; "
            "del sys.argv[1]; sys.exit(main())", _cache_dir(), "sweep", "--system", "rigid", *CLI_CASE,
            "--chunk-size", "1", "--out", str(out)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while not (out / "chunks" / "chunk_00000.npz").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted" in err and "--resume" in err
    stored = sorted(p.name for p in (out / "chunks").iterdir() if p.suffix == ".npz")
    assert 1 <= len(stored) < 4 and not (out / "results.npz").exists()
    # one CPU device per usable core by default: --chunk-size 1 rounded up to the device count
    cores = min(2, len(os.sched_getaffinity(0))) if hasattr(os, "sched_getaffinity") else 1
    assert json.loads((out / "sweep.json").read_text())["chunk_size"] == cores
    assert main(["sweep", "--system", "rigid", *CLI_CASE, "--chunk-size", "1", "--out", str(out), "--resume"]) == 0
    _assert_indices(load_sweep(out).indices, rigid_sweep[1].indices, "clearance", spread=spread("rigid"))


def test_default_cpu_devices_one_per_core_unless_forced_or_resumed_on_another_chunk(tmp_path, monkeypatch):
    from jaxarray.cli._options import default_cpu_devices

    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 1, 2, 3}, raising=False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")
    assert default_cpu_devices(tmp_path / "new") == 4
    for chunks, devices in (((6,), 3), ((25,), 1), ((8,), 4), ((0,), 4), ((8, 6), 2)):  # stored sweeps under out:
        out = tmp_path / "x".join(map(str, chunks))                           # the most up to 4 dividing each chunk
        for k, chunk in enumerate(chunks):
            (out / f"sweep{k}").mkdir(parents=True)
            (out / f"sweep{k}" / "sweep.json").write_text(json.dumps({"chunk_size": chunk}))
        assert default_cpu_devices(out) == devices, chunks
    (tmp_path / "6" / "sweep0" / "sweep.json").write_text("{not json")  # damaged: left to the sweep to report
    assert default_cpu_devices(tmp_path / "6") == 4
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=3")  # forced: JAX's count stands
    assert default_cpu_devices(tmp_path / "new") == 1


def test_importing_jaxarray_starts_no_jax_backend():
    """So that a multi-host driver may import jaxarray before ``jax.distributed.initialize()`` (not
    ``jaxarray.optimize``: importing evosax creates arrays)."""
    code = ("import jaxarray, jaxarray.sweeps, jaxarray.cli\n"
            "from jax._src import xla_bridge\n"
            "assert not xla_bridge.backends_are_initialized()\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
