"""``jaxarray reproduce --quick``: the whole study end to end (one run shared by the module), its report
against numbers recomputed from the stored sweeps and a fresh simulation, reuse of finished stages,
and bad input."""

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
from jaxarray.reproduce import ARTIFACTS, STAGES
from jaxarray.results import load_sweep

ROOT = Path(__file__).resolve().parents[1]
SEED_ARTIFACTS = [f"fig{k:02d}" for k in range(8, 20)] + ["table2", "table3", "table4"]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "quick"
    assert main(["reproduce", "--quick", "--out", str(out), "--quiet", "--compile-cache", "off"]) == 0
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
    """Findings 5 and 6 recomputed with numpy from the sweeps' own files."""
    f = load_sweep(study / "sweeps" / "flexible")
    r = load_sweep(study / "sweeps" / "rigid")
    np.testing.assert_allclose(f.designs["stiffness"], r.designs["stiffness"])
    findings = {x["finding"]: x for x in json.loads((study / "findings.json").read_text())}
    earlier = np.mean(f.indices["latch_time"] < r.indices["latch_time"])
    assert findings[5]["numbers"]["fraction_flexible_earlier"] == pytest.approx(earlier)
    assert findings[5]["holds"] == (earlier == 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        q = f.indices["stabilization_time"] / r.indices["stabilization_time"]
    assert findings[6]["numbers"]["median_ratio"] == pytest.approx(np.median(q[np.isfinite(q)]))


def test_table_2_matches_a_fresh_simulation_of_the_rigid_optimum(study):
    """The Table 2 'simulation' column against ja.simulate of the chosen design in a new program."""
    rows = {}
    for line in (study / "tables" / "table2_rigid_optimum.csv").read_text().splitlines()[1:]:
        q, s, sim, _ = line.split(",")
        rows[q] = (float(s), float(sim) if sim else None)
    k, th = rows["stiffness K [N m/rad]"][0], rows["residual preload theta_r [pi rad]"][0]
    params, config = ja.Params(), ja.Config(system="rigid", t_end=5.0)
    ind = ja.compute_indices(ja.simulate(params, ja.Design(k, th * math.pi), config), params)
    assert rows["latch_time [s]"][1] == pytest.approx(float(ind.latch_time), abs=2 * config.dt)
    # With the calibrated latch (free play) a rigid run rattles in the play after latching, and the impacts
    # amplify round-off: the same design in two compiled programs differs by 2.0 % in the impulse sum (measured);
    # F_max of the clearance joints is a chaotic impact peak (5.7 % apart here, measured).
    assert rows["impulse_sum [N s]"][1] == pytest.approx(float(ind.impulse_sum), rel=5e-2)
    assert rows["max_contact_force [N]"][1] == pytest.approx(float(ind.max_contact_force), rel=0.1)
    assert 1.5 - 1e-9 <= rows["latch_time [s]"][0] <= 2.5 + 1e-9        # the surrogate's choice is feasible


def test_a_rerun_reuses_every_stage(study, capsys):
    before = (study / "report.md").read_text()
    assert main(["reproduce", "--quick", "--out", str(study), "--quiet", "--compile-cache", "off"]) == 0
    rec = json.loads((study / "reproduce.json").read_text())
    ran = [s for s in STAGES if s in rec["stages"]]
    assert ran and all(rec["stages"][s]["reused"] for s in ran)
    assert (study / "report.md").read_text() == before
    assert "report written" in capsys.readouterr().out


def test_one_experiment_script_runs_alone_on_the_stored_stages(study):
    proc = subprocess.run([sys.executable, str(ROOT / "experiments" / "fig10_rigid_surfaces.py"), "--out", str(study),
                           "--quick", "--quiet"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "fig10_rigid_surfaces.png" in proc.stdout


def test_other_settings_in_the_same_folder_are_refused(study, capsys):
    assert main(["reproduce", "--out", str(study), "--quiet"]) == 2
    assert "other settings" in capsys.readouterr().err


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
