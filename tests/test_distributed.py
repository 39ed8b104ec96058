"""``jaxarray sweep`` over several processes (``jax.distributed``), on this machine.

Two local processes of one CPU device each, started by ``experiments/slurm_sweep.sh`` in its local mode,
run a sweep whose folder already holds one chunk (so they resume: process 0 alone reads the folder and
shares what it finds), and their table (indices.csv, every array of results.npz) equals bit for bit
that of one process split into 2 CPU devices (``--cpu-devices 2``: the same 2-device mesh, so the same
per-device programs). An error only process 0 can see (the folder holds another sweep) stops both processes with
the same message, and so do processes given different sweeps; bad options are refused before any work.
Every run has a timeout, and a hang kills its processes and fails.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxarray.cli import main

ROOT = Path(__file__).parent.parent
SCRIPT = ROOT / "experiments" / "slurm_sweep.sh"
#: 6 designs in 3 chunks of 2 (one design per device); rigid panels with ideal joints compile fastest.
CASE = ["--system", "rigid", "--joints", "ideal", "--grid", "3x2", "--t-end", "0.05", "--chunk-size", "2",
        "--quiet"]
TIMEOUT = 180


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("SLURM_")}
    # Every process gets the run's XLA flags (conftest.py's code generator: compiles ~2x faster here) except a
    # forced device count, which the sweeps set themselves (--cpu-devices; one device per process).
    flags = [f for f in env.get("XLA_FLAGS", "").split() if not f.startswith("--xla_force_host_platform_device_count")]
    env["XLA_FLAGS"] = " ".join(flags)
    cache = os.environ.get("JAXARRAY_TEST_CACHE", str(ROOT / ".jax_cache"))
    env.update(JAX_COMPILATION_CACHE_DIR=cache, JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="1",
               JAXARRAY=f"{sys.executable} -m jaxarray.cli", LAUNCHER="local", NPROC="2")
    env.update(extra)
    return env


def _run(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess:
    """Run ``args`` in a session of its own; on a timeout kill the whole session (every process) and fail."""
    proc = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        out, err = proc.communicate(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        pytest.fail(f"{' '.join(args[:4])} ... hung (killed after {TIMEOUT} s); stderr:\n{err[-3000:]}")
    return subprocess.CompletedProcess(args, proc.returncode, out, err)


def test_two_processes_resume_and_give_the_one_process_table(tmp_path):
    ref, out = tmp_path / "one_process", tmp_path / "two_processes"
    one = _run([sys.executable, "-m", "jaxarray.cli", "sweep", *CASE, "--cpu-devices", "2", "--out", str(ref)],
               _env())
    assert one.returncode == 0, one.stderr[-3000:]

    (out / "chunks").mkdir(parents=True)  # the middle chunk is already done
    for name in ("sweep.json", "designs.npz", "chunks/chunk_00001.npz"):
        shutil.copy2(ref / name, out / name)
    kept = (out / "chunks" / "chunk_00001.npz").stat().st_mtime_ns
    two = _run(["bash", str(SCRIPT), str(out), *CASE], _env())
    assert two.returncode == 0, two.stderr[-3000:]
    assert two.stdout.count("jaxarray sweep:") == 1 and two.stdout.count("saved ") == 1  # process 0 only

    assert (out / "chunks" / "chunk_00001.npz").stat().st_mtime_ns == kept  # loaded, not recomputed
    assert sorted(p.name for p in (out / "chunks").glob("*.npz")) == [f"chunk_0000{k}.npz" for k in range(3)]
    assert (out / "indices.csv").read_bytes() == (ref / "indices.csv").read_bytes()
    with np.load(ref / "results.npz") as a, np.load(out / "results.npz") as b:
        assert sorted(a.files) == sorted(b.files) and "series_theta" in a.files  # series kept (<= 100 designs)
        for name in a.files:
            if name != "meta":
                assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape, name
                assert a[name].tobytes() == b[name].tobytes(), name
        run_a, run_b = json.loads(str(a["meta"]))["run"], json.loads(str(b["meta"]))["run"]
    assert (run_a["n_devices"], run_a["n_processes"]) == (2, 1)
    assert (run_b["n_devices"], run_b["n_processes"]) == (2, 2)


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_processes_given_different_sweeps_all_refuse(tmp_path):
    """Process 1 is given another grid: both processes find out before any work and exit 2."""
    out, port = tmp_path / "differ", _free_port()
    procs = [subprocess.Popen([sys.executable, "-m", "jaxarray.cli", "sweep", *CASE, "--grid", grid, "--out", str(out),
                               "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2", "--process-id", str(i)],
                              cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              start_new_session=True)
             for i, grid in enumerate(("3x2", "2x2"))]
    try:
        results = [proc.communicate(timeout=TIMEOUT) for proc in procs]
    except subprocess.TimeoutExpired:
        for proc in procs:
            os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"the processes hung (killed after {TIMEOUT} s)")
    for proc, (_, err) in zip(procs, results, strict=True):
        assert proc.returncode == 2, err[-3000:]
        assert "error: process(es) [1] do not run the sweep process 0 runs" in err, err[-3000:]
    assert not out.exists()


def test_an_error_only_process_zero_sees_stops_both(tmp_path):
    """The folder holds another sweep: process 0 finds out, process 1 (which never reads the folder) is told;
    both leave with the same one-line error and exit code 2 instead of waiting for each other."""
    out = tmp_path / "other"
    out.mkdir()
    (out / "sweep.json").write_text(json.dumps({"chunk_size": 2, "fingerprint": "another sweep"}))
    res = _run(["bash", str(SCRIPT), str(out), *CASE], _env())
    assert res.returncode == 2, res.stderr[-3000:]
    message = f"error: {out} holds a different sweep"  # once per process (their lines may interleave)
    assert res.stderr.count(message) == 2 and res.stderr.count("error: ") == 2, res.stderr[-3000:]
    assert sorted(p.name for p in out.iterdir()) == ["sweep.json"]


@pytest.mark.parametrize("options, message", [
    (["--coordinator", "localhost", "--num-processes", "2", "--process-id", "0"], "--coordinator = 'localhost'"),
    (["--coordinator", "host:99999", "--num-processes", "2", "--process-id", "0"], "port in 1..65535"),
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "2", "--process-id", "2"], "--process-id = 2"),
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "0", "--process-id", "0"], "--num-processes = 0"),
    (["--coordinator", "127.0.0.1:1234", "--process-id", "-1"], "--process-id = -1"),
    (["--coordinator", "127.0.0.1:1234", "--num-processes", "2"], "--process-id missing"),
])
def test_bad_process_options_are_refused_before_any_work(tmp_path, capsys, monkeypatch, options, message):
    def never(*args, **kwargs):
        raise AssertionError("jax.distributed must not be started for refused options")

    monkeypatch.setattr("jaxarray.multihost.initialize", never)
    out = tmp_path / "never"
    assert main(["sweep", *CASE, "--out", str(out), *options]) == 2
    err = capsys.readouterr().err
    assert message in err and "error:" in err, err
    assert not out.exists()


def test_distributed_outside_a_cluster_is_refused(tmp_path):
    env = {k: v for k, v in _env().items() if not k.startswith(("OMPI_", "PMI_", "JAX_COORDINATOR"))}
    res = _run([sys.executable, "-m", "jaxarray.cli", "sweep", *CASE, "--out", str(tmp_path / "x"), "--distributed"],
               env)
    assert res.returncode == 2 and "error: jax.distributed" in res.stderr and "give it explicitly" in res.stderr
    assert not (tmp_path / "x").exists()


def test_the_script_refuses_bad_usage(tmp_path):
    res = _run(["bash", str(SCRIPT), str(tmp_path / "x"), *CASE], _env(NPROC="two"))
    assert res.returncode == 2 and "NPROC" in res.stderr
    res = _run(["bash", str(SCRIPT)], _env())
    assert res.returncode == 2 and "usage" in res.stderr
