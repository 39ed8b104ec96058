"""The whole study end to end on a test preset (one run shared by the module): its report against numbers
recomputed from the stored sweeps and a fresh simulation, the held-out and refinement stages, reuse of
finished stages, damaged stored stages, and bad input."""

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import jaxarray as ja
from jaxarray.cli import main
from jaxarray.optimize.hierarchical import HierarchicalSettings
from jaxarray.results import load_sweep
from jaxarray.study import ARTIFACTS, STAGES, Study, StudySettings

ROOT = Path(__file__).resolve().parents[1]
SEED_ARTIFACTS = [f"fig{k:02d}" for k in range(8, 20)] + ["table2", "table3", "table4"]

#: A test preset of the study: the latch angles of tests/test_sweep.py (both hinges latch in 0.62-1.03 s over the
#: box), a 0.2 s impulse window, and a 0.03 rad settling band with less latch free play (0.005 rad) and heavily
#: damped panels (2e-2 s), so that a 1.6 s horizon holds latching, the window and settling (flexible T_s
#: 0.22-0.25 s at the corners, measured; the rigid panels settle at once in that band, T_s = 0); 2 held-out
#: Sobol designs (the fresh stage runs) and 2 rounds with a tolerance no surrogate meets, so the refinement
#: round runs too; the held-out and verification stages padded to the chunk of 4, so they reuse the
#: ensemble's and the first held-out stage's programs; two runs per verified rigid design (the study's default,
#: five, took this module's setup from 134 s to 182 s in CI; test_hierarchical checks the medians). The real
#: `reproduce --quick` is the README's first command and runs with `-m slow` (test_quick_preview_runs_end_to_end).
PARAMS = ja.Params(lock_angle=(0.1 * math.pi, 0.2 * math.pi), impulse_window=0.2, settle_tolerance=0.03,
                   panel_damping=2e-2, latch_free_play=0.005)
OPT = HierarchicalSettings(latch_range=(0.7, 0.95), asa_chains=4, asa_evaluations=200, population_size=16,
                           generations=10, n_verify=1, tolerance=1e-6, max_rounds=2, ts_weight_factors=(1.0, 4.0))
SETTINGS = StudySettings(grid=(2, 2), stiffness_range=(0.3, 0.5), preload_range=(1.5 * math.pi, 2.5 * math.pi),
                         t_end=1.6, n_fresh=2, optimization=OPT, example_design=(0.4, 2.0 * math.pi),
                         series_stiffness=(0.3, 0.5), chunk_size=4, pad_to_chunk=True, rigid_verify_members=2)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "test-preset"
    Study(out, SETTINGS, PARAMS, progress=False).run()
    return out


def test_every_seed_figure_and_table_is_written_and_linked(study):
    index = json.loads((study / "figures" / "index.json").read_text())
    assert set(SEED_ARTIFACTS) <= set(index) == set(ARTIFACTS)
    for key in SEED_ARTIFACTS:
        assert index[key], key
        for f in index[key]:
            assert (study / f).stat().st_size > (10_000 if f.endswith(".png") else 100), f
    report = (study / "report.md").read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(links) >= 12          # Figs 8-19, one image each
    for link in links:
        assert (study / link).is_file(), link
    for k in range(8, 20):
        assert f"figures/fig{k:02d}_" in report, k


def test_report_states_every_finding_as_findings_json(study):
    findings = json.loads((study / "findings.json").read_text())
    assert [f["finding"] for f in findings] == list(range(1, 9))
    report = (study / "report.md").read_text()
    for f in findings:
        row = next(line for line in report.splitlines() if line.startswith(f"| {f['finding']} |"))
        assert ("**yes**" if f["holds"] else "**no**") in row


def test_findings_agree_with_the_stored_sweeps(study):
    """Findings 5 and 6 recomputed with numpy from the sweeps' own files; and no design of these dissipative runs
    at the default steps has its energy rise (status bit 16: the model only dissipates)."""
    from jaxarray.indices import ENERGY_ROSE

    f = load_sweep(study / "sweeps" / "flexible")
    r = load_sweep(study / "sweeps" / "rigid")
    assert not np.any((f.status & ENERGY_ROSE) | (r.status & ENERGY_ROSE))
    np.testing.assert_allclose(f.designs["stiffness"], r.designs["stiffness"])
    findings = {x["finding"]: x for x in json.loads((study / "findings.json").read_text())}
    earlier = np.mean(f.indices["latch_time"] < r.indices["latch_time"])
    assert findings[5]["numbers"]["fraction_flexible_earlier"] == pytest.approx(earlier)
    assert findings[5]["holds"] == (earlier == 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = f.indices["stabilization_time"] / r.indices["stabilization_time"]
    q = q[np.isfinite(q)]  # the criterion's own rule: designs where both T_s exist and the rigid one is > 0
    got = findings[6]["numbers"]["median_ratio"]
    if q.size:
        assert got == pytest.approx(np.median(q))
    else:  # the test preset's rigid panels settle at once (T_s = 0): no ratio, and the finding cannot hold
        assert got is None and not findings[6]["holds"]


def test_table_2_matches_a_fresh_simulation_of_the_rigid_optimum(study):
    """The Table 2 'simulation' column against ja.simulate of the chosen design in a new program."""
    rows = {}
    for line in (study / "tables" / "table2_rigid_optimum.csv").read_text().splitlines()[1:]:
        q, s, sim, _ = line.split(",")
        rows[q] = (float(s), float(sim) if sim else None)
    k, th = rows["stiffness K [N m/rad]"][0], rows["residual preload theta_r [pi rad]"][0]
    config = ja.Config(system="rigid", t_end=SETTINGS.t_end)
    ind = ja.compute_indices(ja.simulate(PARAMS, ja.Design(k, th * math.pi), config), PARAMS)
    assert rows["latch_time [s]"][1] == pytest.approx(float(ind.latch_time), abs=2 * config.dt)
    # With the calibrated latch (free play) a rigid run rattles in the play after latching, and the impacts
    # amplify round-off: the same design in two compiled programs differs by up to 2.0 % in the impulse sum
    # (measured on the quick preview); F_max of the clearance joints is a chaotic impact peak (5.7 % there). The
    # table's column is the median over the rigid verification's round-off members, this run one sample.
    assert rows["impulse_sum [N s]"][1] == pytest.approx(float(ind.impulse_sum), rel=5e-2)
    assert rows["max_contact_force [N]"][1] == pytest.approx(float(ind.max_contact_force), rel=0.1)
    lo, hi = OPT.latch_range
    assert lo - 1e-9 <= rows["latch_time [s]"][0] <= hi + 1e-9        # the surrogate's choice is feasible


def test_the_held_out_and_refinement_stages_ran(study):
    rec = json.loads((study / "reproduce.json").read_text())
    assert {"fresh_flexible", "fresh_rigid"} <= set(rec["stages"])
    padded = [*study.glob("fresh/*/sweep.json"), *study.glob("optimize/*/verify/round_*/sweep.json")]
    assert len(padded) == 6 and all(json.loads(f.read_text())["chunk_size"] == 4 for f in padded)
    errors = json.loads((study / "surrogate" / "errors.json").read_text())
    for system in ("flexible", "rigid"):
        assert len(errors[system]["Sobol"]["latch_time"]) == SETTINGS.n_fresh
        summary = json.loads((study / "optimize" / system / "optimization.json").read_text())
        assert summary["rounds_used"] == 2 and not summary["converged"]  # the tolerance is unreachable
        assert summary["settings"]["verify_members"] == {"flexible": 1, "rigid": 2}[system]
        r1, r2 = summary["rounds"]
        assert r2["training_designs"] > r1["training_designs"]  # round 1's verified designs joined the fit


def test_a_rerun_reuses_every_stage(study):
    before = (study / "report.md").read_text()
    Study(study, SETTINGS, PARAMS, progress=False).run()
    rec = json.loads((study / "reproduce.json").read_text())
    ran = [s for s in STAGES if s in rec["stages"]]
    assert ran and all(rec["stages"][s]["reused"] for s in ran)
    assert (study / "report.md").read_text() == before
    # The stored optimization is data: the archive loads back (no pickle anywhere in the folder).
    assert not list(study.rglob("*.pkl"))
    assert Study.open(study, progress=False).optimization("rigid").system == "rigid"


def test_one_experiment_script_runs_alone_on_the_stored_stages(study):
    """The script opens the folder's study with its own settings (no --quick needed)."""
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "fig10_rigid_surfaces.py"), "--out", str(study),
                           "--quiet"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "fig10_rigid_surfaces.png" in proc.stdout


def test_other_settings_in_the_same_folder_are_refused(study, capsys):
    assert main(["reproduce", "--out", str(study), "--quiet"]) == 2
    assert "other settings" in capsys.readouterr().err
    assert main(["reproduce", "--quick", "--out", str(study), "--quiet"]) == 2


def test_a_damaged_optimization_archive_is_recomputed_with_a_warning(study, tmp_path):
    """A stored optimization that cannot be trusted is computed again (one log line), never loaded."""
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(study, copy)
    archive = copy / "optimize" / "rigid" / "optimization_state.npz"
    archive.write_bytes(archive.read_bytes()[:100])
    lines = []
    opt = Study(copy, SETTINGS, PARAMS, progress=False, log=lines.append).optimization("rigid")
    assert any("optimize_rigid: stored result unreadable" in x and "optimization_state.npz" in x for x in lines)
    assert opt.system == "rigid" and opt.rounds


@pytest.mark.slow
def test_quick_preview_runs_end_to_end(tmp_path, capsys):
    """The README's first command: `jaxarray reproduce --quick` (several minutes on 2 cores)."""
    out = tmp_path / "quick"
    assert main(["reproduce", "--quick", "--out", str(out), "--quiet", "--compile-cache", "off"]) == 0
    assert "report written" in capsys.readouterr().out
    assert len(json.loads((out / "findings.json").read_text())) == 8


@pytest.mark.parametrize("args, message", [
    (["--set", "friction=-1"], "friction"),
    (["--grid", "1x3"], "grid"),
    (["--t-end", "0"], "t_end"),
    (["--set", "nonsense=1"], "nonsense"),
])
def test_bad_input_is_named_before_anything_runs(tmp_path, capsys, args, message):
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "x"), "--quiet", *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x" / "sweeps").exists()


def test_rigid_verify_members_are_checked_with_the_settings():
    assert StudySettings().optimization_settings("rigid").verify_members == 5  # the study's default
    assert SETTINGS.optimization_settings("rigid").verify_members == 2
    assert SETTINGS.optimization_settings("flexible") == OPT
    with pytest.raises(ValueError, match="verify_members must be 1-5"):
        StudySettings(rigid_verify_members=6)
