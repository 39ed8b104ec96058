"""The command line (jaxarray.cli), run in-process; results.py and plots.py through it.

Every simulation here uses ONE configuration (``RUN`` below), so jax compiles once per session.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import jaxarray
from jaxarray import cli
from jaxarray.results import load_run

RUN = ["simulate", "--system", "rigid", "--t-end", "0.05", "--dt", "1e-4", "--output-interval", "1e-3"]
N_SAMPLES = 51  # 0.05 s / 1e-3 s + the initial sample
INDEX_KEYS = ("latch_time", "stabilization_time", "max_contact_force", "impulse_sum", "max_lock_torque",
              "status", "status_text", "failed", "failure_time", "design", "config")


def _run(capsys, argv):
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory):
    """One CLI run with --json, --save and --plot (the file's only compile); module-scoped
    fixtures cannot use capsys, so the output is captured by hand."""
    d = tmp_path_factory.mktemp("cli")
    npz, png = d / "run.npz", d / "fig.png"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(RUN + ["--json", "--save", str(npz), "--plot", str(png)])
    return dict(code=code, out=out.getvalue(), err=err.getvalue(), npz=npz, png=png)


# ---------------------------------------------------------------- simulate (one compile)

def test_json_output_is_one_object_with_the_indices(saved_run):
    assert saved_run["code"] == 0, saved_run["err"]
    data = json.loads(saved_run["out"])  # stdout is pure JSON: the progress went to stderr
    for key in INDEX_KEYS:
        assert key in data, key
    assert data["failed"] is False and data["failure_time"] is None
    assert data["design"] == {"stiffness": 0.2, "residual_preload": math.pi}
    assert data["config"]["system"] == "rigid" and data["config"]["joints"] == "clearance"
    assert data["config"]["t_end"] == 0.05 and data["config"]["dt"] == 1e-4
    assert data["version"] == jaxarray.__version__
    assert data["params"]["journal_radius"] == 0.01
    assert data["samples"] == N_SAMPLES


def test_short_run_does_not_latch(saved_run):
    data = json.loads(saved_run["out"])
    assert data["latch_time"] is None and data["stabilization_time"] is None
    assert data["impulse_sum"] is None
    assert any("latch" in s for s in data["status_text"])
    assert data["hinge_latch_times"] == [None, None]
    # the clearance joints do impact during the first 0.05 s
    assert data["max_contact_force"] > 0 and math.isfinite(data["max_contact_force"])


def test_save_writes_the_named_arrays(saved_run):
    run = load_run(saved_run["npz"])
    n = N_SAMPLES
    assert run["t"].shape == (n,) and run["t"][0] == 0.0 and run["t"][-1] == pytest.approx(0.05)
    for name in ("theta1", "theta2", "phi", "energy"):
        assert run[name].shape == (n,), name
    for name in ("contact_force", "impulse", "psi", "lock_torque", "theta"):
        assert run[name].shape == (n, 2), name
    assert run["ccl_torque"].shape == (n, 1)
    np.testing.assert_array_equal(run["theta"][:, 1], run["theta2"])
    assert np.all(np.isfinite(run["contact_force"])) and np.all(run["contact_force"] >= 0)
    meta = run["meta"]
    assert meta["version"] == jaxarray.__version__
    assert meta["params"]["bearing_radius"] == 0.01005
    assert meta["design"]["stiffness"] == 0.2
    assert meta["config"] == dataclasses.asdict(
        jaxarray.Config(system="rigid", t_end=0.05, dt=1e-4, output_interval=1e-3))
    assert meta["indices"]["latch_time"] is None
    assert meta["indices"]["max_contact_force"] == pytest.approx(json.loads(saved_run["out"])
                                                                 ["max_contact_force"])


def test_plot_writes_a_png(saved_run):
    data = saved_run["png"].read_bytes()
    assert len(data) > 10_000
    assert data[:8] == b"\x89PNG\r\n\x1a\n"


def test_text_summary_has_units_and_status(saved_run, capsys):
    code, out, err = _run(capsys, RUN + ["--quiet"])  # same configuration: no recompile
    assert code == 0, err
    assert "max contact force" in out and " N" in out
    assert "latch time" in out and "status:" in out and "not every latch engaged" in out
    assert err == ""


def test_failed_run_exits_3_without_indices(saved_run, capsys, monkeypatch):
    real = jaxarray.simulate

    def diverging(params, design, config):
        r = real(params, design, config)
        return eqx.tree_at(lambda r: (r.failed, r.failure_time), r, (jnp.array(True), jnp.array(0.0123)))

    monkeypatch.setattr(cli, "simulate", diverging)
    code, out, err = _run(capsys, RUN + ["--json", "--quiet"])
    assert code == 3
    data = json.loads(out)
    assert data["failed"] is True and data["failure_time"] == pytest.approx(0.0123)
    for key in ("latch_time", "stabilization_time", "max_contact_force", "impulse_sum", "max_lock_torque"):
        assert data[key] is None, key
    assert "the run diverged" in data["status_text"]

    code, out, err = _run(capsys, RUN + ["--quiet"])
    assert code == 3
    assert "FAILED" in out and "0.0123" in out
    assert "max contact force" not in out


# ---------------------------------------------------------------- parsing (no compile)

@pytest.mark.parametrize("text, value", [
    ("1.5pi", 1.5 * math.pi), ("pi", math.pi), ("0.5*pi", 0.5 * math.pi), ("1.5π", 1.5 * math.pi),
    ("2.1", 2.1), ("pi/2", 0.5 * math.pi), ("2 pi", 2 * math.pi), ("1PI", math.pi),
])
def test_parse_angle(text, value):
    assert cli.parse_angle(text) == pytest.approx(value, rel=1e-15)


def test_parse_set_overrides_params():
    params, changes = cli.parse_set(["friction=0.2", "lock_angle=0.5pi,pi", "bearing-radius=0.0101"])
    assert params.friction == 0.2 and params.bearing_radius == 0.0101
    assert params.lock_angle == pytest.approx((0.5 * math.pi, math.pi))
    assert set(changes) == {"friction", "lock_angle", "bearing_radius"}


BAD_INPUTS = [
    (["--stiffness", "0"], "stiffness"),
    (["--stiffness", "-0.2"], "stiffness"),
    (["--stiffness", "nan"], "stiffness"),
    (["--stiffness", "abc"], "stiffness"),
    (["--dt", "0"], "dt"),
    (["--dt", "-1e-4"], "dt"),
    (["--dt", "inf"], "dt"),
    (["--t-end", "0"], "t_end"),
    (["--t-end", "nan"], "t_end"),
    (["--output-interval", "-1"], "output_interval"),
    (["--dt", "0.01", "--output-interval", "0.001"], "dt"),
    (["--residual-preload", "abc"], "residual_preload"),
    (["--residual-preload", "nan"], "residual_preload"),
    (["--residual-preload=-1"], "residual_preload"),
    (["--residual-preload", "-1pi"], "residual_preload = -3.14"),  # a minus and a digit: a value, not an option
    (["--dt", "-1e-3"], "dt = -0.001"),
    (["--set", "bearing_radius=0.01"], "bearing_radius"),
    (["--set", "journal_radius=0.02"], "journal_radius"),
    (["--set", "no_such_param=1"], "no_such_param"),
    (["--set", "friction"], "friction"),
    (["--set", "friction=abc"], "friction"),
    (["--set", "hub_mass=-5"], "hub_mass"),
    (["--set", "restitution=inf"], "restitution"),
    (["--set", "lock_angle=1"], "lock_angle"),
    (["--set", "lock_angle=0.5pi,2.2pi"], "lock_angle"),  # the folded hinge would read as a full turn
    (["--system", "floppy"], "--system"),
    (["--plot", "fig.notaformat"], "--plot"),
]


@pytest.mark.parametrize("extra, name", BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_exits_2_naming_the_parameter(capsys, monkeypatch, extra, name):
    def must_not_run(*a, **k):
        raise AssertionError("simulate called on invalid input")

    monkeypatch.setattr(cli, "simulate", must_not_run)
    code, out, err = _run(capsys, RUN + extra)
    assert code == 2
    assert out == ""
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, err
    assert name in lines[0], lines[0]


def test_no_command_prints_help_and_exits_2(capsys):
    code, out, err = _run(capsys, [])
    assert code == 2 and "simulate" in err


# ---------------------------------------------------------------- params

def test_params_json_lists_the_defaults(capsys):
    code, out, _ = _run(capsys, ["params", "--json"])
    assert code == 0
    data = json.loads(out)
    # MODEL.md §2 values, written out independently of Params
    assert data["journal_radius"] == 0.01
    assert data["bearing_radius"] == 0.01005
    assert data["hub_mass"] == 100.0
    assert data["restitution"] == 0.9 and data["friction"] == 0.1
    assert data["lock_angle"] == pytest.approx([0.5 * math.pi, math.pi])
    assert data["ccl_stiffness"] == 50.0
    # Calibrated in issue 8 (README "Calibration"); MODEL.md §2 had 5e3 N m/rad and no free play.
    assert data["latch_stiffness"] == 3.0e3 and data["latch_free_play"] == 0.03
    assert set(data) == {f.name for f in dataclasses.fields(jaxarray.Params)}


def test_params_table_has_units_for_every_field(capsys):
    code, out, _ = _run(capsys, ["params"])
    assert code == 0
    names = [f.name for f in dataclasses.fields(jaxarray.Params)]
    assert set(names) <= set(cli.PARAM_UNITS), "add the new Params fields to cli.PARAM_UNITS"
    rows = {line.split()[0]: line for line in out.splitlines()[1:]}
    assert set(rows) == set(names)
    assert "0.01005" in rows["bearing_radius"] and " m " in rows["bearing_radius"]
    assert "kg m^2" in rows["hub_inertia"]


# ---------------------------------------------------------------- console script (no compile)

def _script() -> list[str]:
    exe = Path(sys.executable).with_name("jaxarray")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "jaxarray.cli"]


def test_console_script_help():
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    top = subprocess.run(_script() + ["--help"], capture_output=True, text=True, timeout=120, env=env)
    assert top.returncode == 0, top.stderr
    assert "simulate" in top.stdout and "params" in top.stdout
    sim = subprocess.run(_script() + ["simulate", "--help"], capture_output=True, text=True, timeout=120,
                         env=env)
    assert sim.returncode == 0, sim.stderr
    text = " ".join(sim.stdout.split())
    for option in ("--system", "--joints", "--stiffness", "--residual-preload", "--t-end", "--dt",
                   "--output-interval", "--json", "--save", "--plot", "--set"):
        assert option in text, option
    for unit in ("[N m/rad]", "[rad]", "[s]", "1.5pi", "default: 0.2", "default: 8.0", "default: 1pi",
                 "default: flexible", "default: clearance", f"{jaxarray.Config().dt:g} with clearance joints",
                 f"ideal joints {jaxarray.Config(joints='ideal').dt:g} flexible",
                 f"{jaxarray.Config(system='rigid', joints='ideal').dt:g} rigid"):
        assert unit in text, unit
    assert "Traceback" not in sim.stderr


def test_params_toml_round_trips_and_presets_load(capsys, tmp_path):
    """`jaxarray params --toml` writes a file that --params reads back to the same values; --set wins over
    the file; the shipped presets load, and 'model' holds MODEL.md §2's latch (no free play)."""
    from jaxarray.params_file import load_params

    code, out, _ = _run(capsys, ["params", "--toml", "--set", "friction=0.2"])
    assert code == 0
    path = tmp_path / "p.toml"
    path.write_text(out)
    params, changes = load_params(path)
    assert params.friction == 0.2 and len(changes) == len(dataclasses.fields(jaxarray.Params))
    code, out, _ = _run(capsys, ["params", "--json", "--params", str(path), "--set", "friction=0.3"])
    data = json.loads(out)
    assert code == 0 and data["friction"] == 0.3
    for name in ("calibrated", "model"):
        code, out, _ = _run(capsys, ["params", "--json", "--params", name])
        assert code == 0
    assert json.loads(out)["latch_free_play"] == 0.0 and json.loads(out)["latch_damping"] == 10.0
    code, out, _ = _run(capsys, ["params", "--json", "--params", "calibrated"])
    assert json.loads(out) == jaxarray.Params().as_dict()


@pytest.mark.parametrize("text, word", [("friction = 'high'\n", "must be a number"),
                                        ("frictio = 0.1\n", "unknown parameter"),
                                        ("lock_angle = 1.0\n", "array"),
                                        ("[params\n", "not valid TOML"),
                                        ("[other]\nfriction = 0.1\n", "only a [params] table")])
def test_bad_params_file_exits_2_naming_it(capsys, tmp_path, text, word):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, _, err = _run(capsys, RUN + ["--params", str(path)])
    assert code == 2 and word in err and "bad.toml" in err
    code, _, err = _run(capsys, RUN + ["--params", "nosuchpreset"])
    assert code == 2 and "nosuchpreset" in err


def test_sweep_summary_warns_of_designs_whose_energy_rose(capsys):
    """The sweep summary names the designs with status bit 16 (ENERGY_ROSE) in a warning line, and prints none
    when no design has it (a synthetic 1 x 3 sweep: only the summary's text is checked)."""
    from types import SimpleNamespace

    from jaxarray.cli.sweep import _print_summary
    from jaxarray.indices import ENERGY_ROSE, INDEX_NAMES

    def summary(status):
        n = len(status)
        result = jaxarray.SweepResult(
            designs={"stiffness": np.full(n, 0.3), "residual_preload": np.full(n, math.pi)}, varied={},
            indices={k: np.ones(n) for k in INDEX_NAMES}, status=np.asarray(status), failure_time=np.full(n, np.nan),
            hinge_latch_time=np.ones((n, 2)), newton_iterations=np.ones(n), newton_correction=np.zeros(n),
            params=jaxarray.Params(), config=jaxarray.Config())
        _print_summary(result, SimpleNamespace(grid=(1, n), out="somewhere"), None, 1.0)
        return capsys.readouterr().out

    assert "warning" not in summary([0, 0, 0])
    line = next(x for x in summary([0, ENERGY_ROSE, ENERGY_ROSE | 4]).splitlines() if "warning" in x)
    assert "in 2 design(s)" in line and line.endswith(": 1, 2") and "smaller --dt" in line


@pytest.fixture
def jax_cache_settings():
    """JAX's compilation-cache settings, restored after the test (the suite's own cache stays in use)."""
    import jax

    names = ("jax_compilation_cache_dir", "jax_enable_compilation_cache", "jax_compilation_cache_max_size",
             "jax_persistent_cache_min_compile_time_secs")
    saved = {n: getattr(jax.config, n) for n in names}
    yield jax.config
    for n, v in saved.items():
        jax.config.update(n, v)


def test_compile_cache_option_of_every_compiling_command(jax_cache_settings, tmp_path, monkeypatch, capsys):
    from jaxarray.cli._options import COMPILE_CACHE_BYTES, use_compile_cache

    config = jax_cache_settings
    for command in ("simulate", "sensitivity", "sweep", "optimize", "robust", "reproduce"):
        code, out, _ = _run(capsys, [command, "--help"])
        assert code == 0 and "--compile-cache DIR" in out, command
    suite = config.jax_compilation_cache_dir
    use_compile_cache(None)                       # one already set (here: the suite's) is kept
    assert config.jax_compilation_cache_dir == suite and config.jax_enable_compilation_cache
    use_compile_cache(str(tmp_path / "mine"))     # an explicit folder wins, bounded in size
    assert config.jax_compilation_cache_dir == str(tmp_path / "mine")
    assert config.jax_compilation_cache_max_size == COMPILE_CACHE_BYTES
    use_compile_cache("off")
    assert not config.jax_enable_compilation_cache
    config.update("jax_enable_compilation_cache", True)
    config.update("jax_compilation_cache_dir", None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    use_compile_cache(None)                       # none set: the user's cache folder
    assert config.jax_compilation_cache_dir == str(tmp_path / "xdg" / "jaxarray" / "xla")
    assert config.jax_persistent_cache_min_compile_time_secs == 1.0


def test_newton_iterations_option_fixes_the_newton_count():
    """``--newton-iterations N`` gives newton_iterations = newton_max_iterations = N (every model command); without it
    the adaptive default of Config."""
    from jaxarray.cli import build_parser
    from jaxarray.cli._options import model_config

    for command in ("simulate", "sweep", "sensitivity"):
        extra = ["--out", "unused"] if command == "sweep" else []
        fixed = model_config(build_parser().parse_args([command, *extra, "--newton-iterations", "3"]))
        assert (fixed.newton_iterations, fixed.newton_max_iterations) == (3, 3), command
        default = model_config(build_parser().parse_args([command, *extra]))
        assert (default.newton_iterations, default.newton_max_iterations) == (1, 20), command
