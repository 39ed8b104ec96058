"""Bad input and damaged files: refused before any work with one line naming the value or file, or
recomputed with a warning; never trusted, never a traceback (issue 16)."""

import json
import logging
import math
import shutil
import warnings

import jax
import numpy as np
import pytest

import jaxarray as ja
from jaxarray.cli import check_work, main
from jaxarray.design import design_grid
from jaxarray.indices import INDEX_NAMES
from jaxarray.sweeps import DamagedChunkWarning, SweepMismatchError, sweep

PARAMS = ja.Params(lock_angle=(0.1 * math.pi, 0.2 * math.pi), impulse_window=0.2)
DESIGNS = design_grid((0.3, 0.5), (1.5 * math.pi, 2.5 * math.pi), (2, 2))
CONFIG = ja.Config(system="rigid", t_end=1.2)  # the case of test_sweep.py (its compiled program is cached)


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("stored") / "sweep"
    return out, sweep(PARAMS, DESIGNS, CONFIG, out=out, chunk_size=2, progress=False, grid_shape=(2, 2))


def _copy(stored, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(stored[0], out)
    return out


def _resume(out, params=PARAMS):
    computed = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sweep(params, DESIGNS, CONFIG, out=out, resume=True, progress=False, grid_shape=(2, 2), chunk_size=2,
                    on_chunk=lambda k, n: computed.append(k))
    return res, computed, [str(w.message) for w in caught if issubclass(w.category, DamagedChunkWarning)]


def _same(a, b):
    for name in INDEX_NAMES:
        np.testing.assert_array_equal(a.indices[name], b.indices[name], err_msg=name)


@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage", "missing-array"])
def test_a_damaged_chunk_is_simulated_again_with_a_warning(stored, tmp_path, damage):
    out = _copy(stored, tmp_path)
    chunk = out / "chunks" / "chunk_00001.npz"
    raw = chunk.read_bytes()
    if damage == "missing-array":
        with np.load(chunk) as data:
            arrays = {k: data[k] for k in data.files if k != "impulse_sum"}
        np.savez(chunk, **arrays)
    else:
        chunk.write_bytes({"empty": b"", "truncated": raw[: len(raw) // 3], "garbage": b"PK\x03\x04junk" * 50}[damage])
    res, computed, warned = _resume(out)
    assert computed == [1] and len(warned) == 1 and "chunk_00001.npz" in warned[0]
    _same(res, stored[1])  # the same program: bitwise


def test_swapped_or_foreign_chunks_are_never_used(stored, tmp_path):
    out = _copy(stored, tmp_path)
    a, b = out / "chunks" / "chunk_00000.npz", out / "chunks" / "chunk_00001.npz"
    tmp = out / "chunks" / "x"
    a.rename(tmp)
    b.rename(a)
    tmp.rename(b)
    res, computed, warned = _resume(out)
    assert computed == [0, 1] and len(warned) == 2 and all("designs" in w for w in warned)
    _same(res, stored[1])


def test_a_folder_without_its_manifest_is_refused_unless_resumed(stored, tmp_path):
    out = _copy(stored, tmp_path)
    (out / "sweep.json").unlink()
    with pytest.raises(SweepMismatchError, match="no sweep.json"):
        sweep(PARAMS, DESIGNS, CONFIG, out=out, progress=False)
    # Resumed with other settings: the old chunks belong to another sweep and are simulated again.
    other = PARAMS.replace(impulse_window=0.1)
    res, computed, warned = _resume(out, other)
    assert computed == [0, 1] and len(warned) == 2 and all("another sweep" in w for w in warned)
    _same(res, sweep(other, DESIGNS, CONFIG, chunk_size=2, progress=False))


def test_a_folder_without_its_manifest_resumed_with_its_settings_keeps_the_chunks(stored, tmp_path):
    out = _copy(stored, tmp_path)
    (out / "sweep.json").unlink()
    res, computed, warned = _resume(out)
    assert computed == [] and warned == []
    _same(res, stored[1])


def test_a_corrupt_manifest_is_a_clean_error(stored, tmp_path, capsys):
    out = _copy(stored, tmp_path)
    for text in ("{not json", "[1, 2]", ""):
        (out / "sweep.json").write_text(text)
        with pytest.raises(SweepMismatchError, match="sweep.json is unreadable"):
            sweep(PARAMS, DESIGNS, CONFIG, out=out, resume=True, progress=False)
    assert main(["sweep", "--system", "rigid", "--grid", "2x2", "--stiffness-range", "0.3", "0.5",
                 "--preload-range", "1.5pi", "2.5pi", "--t-end", "1.2", "--set", "lock_angle=0.1pi,0.2pi",
                 "--set", "impulse_window=0.2", "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "sweep.json is unreadable" in err


def test_the_chunk_size_never_exceeds_the_designs(tmp_path):
    """Both sweeps run the program of ``stored`` (chunks of 2; no new compile)."""
    two = ja.Design(stiffness=np.array([0.3, 0.5]), residual_preload=np.array([1.5 * math.pi, 2.5 * math.pi]))
    res = sweep(PARAMS, two, CONFIG, out=tmp_path / "s", chunk_size=25, progress=False)
    assert res.meta["chunk_size"] == 2 and len(res) == 2
    # pad=True keeps the chunk (to reuse its program): one design padded to 2, the padding dropped.
    one = ja.Design(stiffness=np.array([0.3]), residual_preload=np.array([1.5 * math.pi]))
    padded = sweep(PARAMS, one, CONFIG, chunk_size=2, pad=True, progress=False)
    assert padded.meta["chunk_size"] == 2 and len(padded) == 1
    for name in INDEX_NAMES:  # the same program, the same design in the same lane: bitwise
        np.testing.assert_array_equal(padded.indices[name], res.indices[name][:1], err_msg=name)


def test_a_sweep_with_series_runs_the_program_of_one_without(stored, caplog):
    """One chunk program per configuration: ``stored`` (series=False) compiled it, and the same sweep keeping its
    series compiles nothing new (the program returns the series either way; series=False drops them on the host).
    Same program, same lanes: the indices are bitwise equal, and the series are the runs' samples (the hinges start
    at 0 and reach their lock angles)."""
    with caplog.at_level(logging.WARNING), jax.log_compiles():
        res = sweep(PARAMS, DESIGNS, CONFIG, chunk_size=2, series=True, progress=False, grid_shape=(2, 2))
    assert [r for r in caplog.records if r.getMessage().startswith("Compiling")] == []
    _same(res, stored[1])
    theta = res.series["theta"]
    assert theta.shape == (4, CONFIG.n_outputs + 1, 2) and np.all(np.abs(theta[:, 0]) < 1e-15)
    assert np.all(np.max(theta, axis=1) >= np.asarray(PARAMS.lock_angle))


# --- the CLI: refused before any work, one line, exit 2, nothing written ---------------------------------------

BAD_SIMULATE = [
    (["--set", "friction=0.1", "--set", "friction=0.2"], "given twice"),
    (["--set", "friction=0.1pi"], "angle fields only"),
    (["--dt", "7e-4"], "nearest valid: dt = 0.0005 or 0.001"),
    (["--dt", "1e-300"], "steps"),
    (["--dt", "1e-17"], "steps"),
    (["--t-end", "1.2345"], "nearest valid: t_end = 1.234 or 1.235"),
    (["--residual-preload=--"], "residual_preload"),
    (["--t-end", "7000", "--dt", "1e-6"], "7e+09 steps"),
    (["--t-end", "900", "--dt", "1e-6", "--output-interval", "1e-6"], "GiB"),
]


@pytest.mark.parametrize("extra,message", BAD_SIMULATE)
def test_bad_simulate_input_is_one_line_and_exit_2(capsys, extra, message):
    assert main(["simulate", "--system", "rigid", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.startswith("error:") and err.count("\n") == 1, err


def test_unwritable_outputs_are_refused_before_the_run(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for flag in ("--save", "--plot"):
        assert main(["simulate", "--system", "rigid", "--t-end", "0.01", flag, str(blocker / "run.npz")]) == 2
        assert "is a file" in capsys.readouterr().err
    assert main(["simulate", "--system", "rigid", "--t-end", "0.01", "--save", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    for command in (["sweep", "--grid", "2x2"], ["reproduce", "--quick"]):
        assert main([*command, "--out", str(blocker)]) == 2
        err = capsys.readouterr().err
        assert "is a file" in err and err.count("\n") == 1
    assert blocker.read_text() == "x"


def test_a_corrupt_study_record_is_a_clean_error(tmp_path, capsys):
    (tmp_path / "reproduce.json").write_text('{"truncated": ')
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "reproduce.json is unreadable" in err and err.count("\n") == 1


def test_work_beyond_the_limits_names_the_estimate_and_the_flag():
    config = ja.Config(system="flexible", t_end=8.0)
    check_work(config, 25, True)  # the seed's sweep
    with pytest.raises(ja.InvalidParameterError, match=r"design-steps.*--allow-large"):
        check_work(config, 10_000, False)
    with pytest.raises(ja.InvalidParameterError, match=r"GiB.*--allow-large"):
        check_work(config, 2_000, True)
    check_work(config, 10_000, True, allow_large=True)


def test_huge_sample_counts_are_refused(tmp_path):
    from jaxarray.uncertainty import SpecError, load_spec

    spec = tmp_path / "u.toml"
    spec.write_text("[sampling]\nn_samples = 1000000000\n[parameters.friction]\ndistribution = 'uniform'\n"
                    "low = 0.05\nhigh = 0.2\n")
    with pytest.raises(SpecError, match="n_samples = 1000000000"):
        load_spec(spec)


# --- the Python API: non-scalar values outside vmap, wrong types, each naming the field ------------------------

def test_simulate_refuses_a_batched_design_outside_vmap():
    two = ja.Design(stiffness=np.array([0.2, 0.3]), residual_preload=math.pi)
    with pytest.raises(ja.InvalidParameterError, match="design stiffness has shape"):
        ja.simulate(ja.Params(), two, ja.Config(system="rigid", t_end=0.01))
    with pytest.raises(ja.InvalidParameterError, match="friction has shape"):
        ja.simulate(ja.Params(friction=np.array([0.1, 0.2])), ja.Design(), ja.Config(system="rigid", t_end=0.01))


@pytest.mark.parametrize("field,value", [("newton_stop_tol", 0.0), ("newton_stop_tol", float("nan")),
                                         ("newton_tol", -1e-5), ("newton_iterations", 0), ("newton_stop", "fast"),
                                         ("newton_start", "zero")])
def test_bad_newton_settings_are_refused_by_name(field, value):
    with pytest.raises(ja.InvalidParameterError, match=f"{field} = "):
        ja.Config(**{field: value})


@pytest.mark.parametrize("field,value", [("friction", "high"), ("restitution", None), ("panel_modulus", []),
                                         ("friction", "0.1"), ("friction", True)])
def test_type_errors_name_the_field(field, value):
    """A number written as a string, None or a bool is refused by name, as NumPy's float() would take the first
    and the last (friction "0.1" used to pass validation and fail inside JAX's tracing)."""
    with pytest.raises(ja.InvalidParameterError, match=f"{field} = .* (is not a number|holds no value)"):
        ja.validate_params(ja.Params().replace(**{field: value}))


def test_lock_angles_stay_inside_the_hinge_angle_window():
    """A hinge angle is measured within pi of half its lock angle: at 1.9 pi the folded hinge still reads 0, at
    2.2 pi it would read 2 pi (a full turn, so the run would start latched); such lock angles are refused by name,
    and so is one whose overtravel and free play reach past the window."""
    system = ja.ArraySystem(ja.Config(system="rigid"))
    near = ja.Params(lock_angle=(0.5 * math.pi, 1.9 * math.pi))
    ja.validate_params(near, n_hinges=2)
    np.testing.assert_allclose(np.asarray(system.hinge_angles(system.initial_coords(near), near)), 0.0, atol=1e-12)
    for bad in (ja.Params(lock_angle=(0.5 * math.pi, 2.2 * math.pi)),
                ja.Params(lock_angle=(0.5 * math.pi, 1.9 * math.pi), latch_overtravel=0.4)):
        with pytest.raises(ja.InvalidParameterError, match=r"lock_angle = .* must be < 2 pi - 2 \(latch_overtravel"):
            ja.validate_params(bad, n_hinges=2)


def test_per_hinge_values_of_the_wrong_length_are_named_with_their_value():
    with pytest.raises(ja.InvalidParameterError, match=r"spring_ratio = \[2.\] has shape \(1,\); the configuration "
                                                        "has 2 hinges, one value each"):
        ja.validate_params(ja.Params(spring_ratio=(2.0,)), n_hinges=2)


def test_config_takes_numpy_scalars_as_numbers_and_refuses_other_types():
    """NumPy integers and floats are numbers (they were refused as "must be an integer"); stored as Python numbers,
    so equal configurations are one static argument (one compiled program). Bools and strings are refused."""
    c = ja.Config(n_panels=np.int64(3), t_end=np.float64(2.0), rho_inf=np.float64(0.5))
    assert c == ja.Config(n_panels=3, t_end=2.0, rho_inf=0.5) and hash(c) == hash(ja.Config(n_panels=3, t_end=2.0,
                                                                                               rho_inf=0.5))
    assert type(c.n_panels) is int and type(c.t_end) is float
    for field, value, word in (("n_panels", True, "an integer"), ("rho_inf", "0.5", "a number"),
                               ("rho_inf", None, "a number"), ("t_end", "1", "a number")):
        with pytest.raises(ja.InvalidParameterError, match=f"{field} = .* must be {word}"):
            ja.Config(**{field: value})


def test_ideal_joints_with_an_undamped_integrator_warn_that_their_reactions_grow():
    """rho_inf above IDEAL_JOINT_RHO_INF_MAX with ideal joints: a warning naming the value (the reactions' growth
    itself: test_integrator's slow test and benchmarks/rho_inf_reactions.py); clearance joints (no joint
    multipliers) and rho_inf up to the limit run silently."""
    from jaxarray.config import IDEAL_JOINT_RHO_INF_MAX

    with pytest.warns(UserWarning, match=r"rho_inf = 1.0 with ideal joints: above 0.95 the joint reactions"):
        ja.Config(joints="ideal", rho_inf=1.0)
    with pytest.warns(UserWarning, match="rho_inf = 0.99"):
        ja.Config(rho_inf=0.99).replace(joints="ideal", system="rigid")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ja.Config(joints="clearance", rho_inf=1.0)
        ja.Config(joints="ideal", rho_inf=IDEAL_JOINT_RHO_INF_MAX)


def test_rigid_clearance_joints_with_contact_damping_under_an_undamped_integrator_warn():
    """rho_inf above CONTACT_RHO_INF_MAX with rigid panels on clearance joints with contact damping (restitution < 1):
    a warning naming the value (the failure itself: benchmarks/rho_inf_dissipation.py, where friction alone runs
    through; simulate's path: test_system's first-impacts test); restitution 1 (friction or not), rho_inf up to the
    limit, flexible panels and ideal joints (their own warning) stay silent."""
    from jaxarray.config import CONTACT_RHO_INF_MAX, warn_undamped_contact

    rigid = ja.Config(system="rigid", rho_inf=1.0)
    with pytest.warns(UserWarning, match=r"rho_inf = 1.0 with rigid panels on clearance joints with contact damping"):
        warn_undamped_contact(rigid, ja.Params())
    with pytest.warns(UserWarning, match="rho_inf = 0.99"):  # a batch: any design with restitution < 1
        warn_undamped_contact(rigid.replace(rho_inf=0.99), ja.Params(restitution=np.array([1.0, 0.9])))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warn_undamped_contact(rigid, ja.Params(restitution=1.0))
        warn_undamped_contact(rigid, ja.Params(restitution=np.ones(3), friction=np.full(3, 0.2)))
        warn_undamped_contact(rigid.replace(rho_inf=CONTACT_RHO_INF_MAX), ja.Params())
        warn_undamped_contact(rigid.replace(system="flexible"), ja.Params())
        warn_undamped_contact(ja.Config(system="rigid", joints="ideal", rho_inf=0.95), ja.Params())


def test_a_stored_results_file_holds_no_code(stored):
    with np.load(stored[0] / "results.npz", allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)
    assert json.loads((stored[0] / "sweep.json").read_text())["n_designs"] == 4


@pytest.mark.parametrize("damage", ["empty", "truncated", "npy", "meta-list", "folder-without-results"])
def test_plot_of_a_damaged_results_file_is_one_line(stored, tmp_path, capsys, damage):
    out = _copy(stored, tmp_path)
    results = out / "results.npz"
    raw = results.read_bytes()
    if damage == "empty":
        results.write_bytes(b"")
    elif damage == "truncated":
        results.write_bytes(raw[: len(raw) // 2])
    elif damage == "npy":
        results.unlink()
        np.save(out / "x.npy", np.zeros(3))
        (out / "x.npy").rename(results)
    elif damage == "meta-list":
        with np.load(results) as data:
            arrays = {k: data[k] for k in data.files}
        arrays["meta"] = np.asarray("[1, 2]")
        np.savez(results, **arrays)
    else:
        results.unlink()
    assert main(["plot", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1 and "results.npz" in err, err
    assert not (out / "figures").exists()


def test_a_grid_shape_must_be_two_whole_sizes():
    """A fractional size was truncated in silence ((2.7, 1) gave 2 designs); NumPy integers are whole sizes."""
    for bad in ((2.7, 1), (2,), (True, 2), ("2", 2)):
        with pytest.raises(ja.InvalidParameterError, match="grid shape = .* must be two integers"):
            design_grid(shape=bad)
    assert design_grid(shape=(np.int64(2), 3)).stiffness.shape == (6,)
