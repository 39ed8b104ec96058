"""The seed's whole study on our model, from one call (``jaxarray reproduce``; seed §4, MODEL.md §5-6).

Stages, each stored under the output folder ``DIR`` as it finishes and reused by a rerun:

1. ``sweep_<system>``: the (K, theta_r) grid sweep of both systems with time series (``DIR/sweeps/``;
   resumable by chunks);
2. ``fresh_<system>``: scrambled-Sobol designs inside the box, held out from every fit (``DIR/fresh/``);
3. ``optimize_<system>``: the hierarchical optimization (RBF surrogates, ASA feasible region, NSGA-II,
   weighted choice, T_s-weight redesign) with full-model verification (``DIR/optimize/``), the flexible
   system first so the rigid redesign can be compared with its optimum;
4. ``surrogate_errors``: the round-1 surrogates' errors at the training designs (leave-one-out), at the
   Sobol designs and at the verification designs (``DIR/surrogate/``);
5. ``findings``: MODEL.md §6's findings 1-8 checked with :func:`jaxarray.findings.check`;
6. ``figures``: every figure and table analog of the seed (:data:`ARTIFACTS`: Figs 8-19, Tables 2-4)
   in ``DIR/figures/`` and ``DIR/tables/``;
7. ``report``: ``DIR/report.md`` (and ``report.json``) stating each finding with its numbers.

``DIR/reproduce.json`` records the settings (a rerun with other settings is refused) and each finished
stage with its wall time. :class:`Study` computes any stage on demand, so one figure can be made alone
(``experiments/figNN_*.py``).
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .config import Config
from .design import PRELOAD_RANGE, STIFFNESS_RANGE, sobol_designs
from .findings import FINDINGS, check
from .optimize.archive import ArchiveError, load_optimization_archive, save_optimization_archive
from .optimize.hierarchical import HierarchicalSettings, Optimization, optimize_design
from .params import Design, Params
from .results import (
    INDEX_NAMES,
    INDEX_UNITS,
    SweepResult,
    _fit_targets,
    atomic_open,
    jsonable,
    load_sweep,
    optimization_summary,
    save_optimization,
    write_table,
    write_text,
)

__all__ = ["StudySettings", "Study", "ARTIFACTS", "STAGES", "ReproduceMismatchError", "run_artifact"]

SYSTEMS = ("flexible", "rigid")
#: Stages in run order (``fresh_*`` only when ``n_fresh > 0``).
STAGES = ("sweep_flexible", "sweep_rigid", "ensemble_rigid", "fresh_flexible", "fresh_rigid", "optimize_flexible",
          "optimize_rigid", "surrogate_errors", "findings", "figures", "report")


class ReproduceMismatchError(ValueError):
    """The output folder holds a study run with other settings."""


@dataclasses.dataclass(frozen=True)
class StudySettings:
    """What the study runs (units: N m/rad, rad, s).

    grid: (n_K, n_theta) sweep designs (seed: 5 x 5); stiffness_range, preload_range: the design box
    (seed: K in [0.1, 0.5] N m/rad, theta_r in [0.5, 2.5] pi rad); t_end: simulated time [s] (8 s covers
    latching, the 2 s impulse window and settling over the whole box); n_fresh: Sobol designs held out for
    the surrogate error analysis; optimization: the hierarchical optimization's settings; example_design:
    (K, theta_r) of Figs 8-9 (seed §4.1: 0.2 N m/rad, pi; the nearest grid design is used);
    series_stiffness: K of Figs 12-13 (first) and Fig 15 (all) (seed: 0.1 and 0.2 N m/rad); chunk_size:
    designs per compiled sweep call (None: the sweep's default, 25 per device, the whole 5 x 5 grid at once:
    a flexible batch of 5 costs ~2.4x per design-step what one of 25 does on 2 cores, so smaller chunks buy
    finer resumption at that price; not part of the study's fingerprint, and a resumed sweep keeps the
    chunking it was started with); quick: the coarse preview.
    """

    grid: tuple[int, int] = (5, 5)
    stiffness_range: tuple[float, float] = STIFFNESS_RANGE
    preload_range: tuple[float, float] = PRELOAD_RANGE
    t_end: float = 8.0
    n_fresh: int = 16
    optimization: HierarchicalSettings = HierarchicalSettings()
    example_design: tuple[float, float] = (0.2, math.pi)
    series_stiffness: tuple[float, ...] = (0.1, 0.2)
    chunk_size: int | None = None
    quick: bool = False

    def __post_init__(self):
        if len(self.grid) != 2 or min(self.grid) < 2:
            raise ValueError(f"grid must be two integers >= 2 (both K and theta_r vary), got {self.grid}")
        for name in ("stiffness_range", "preload_range"):
            lo, hi = getattr(self, name)
            if not (0 < lo < hi and math.isfinite(hi)):
                raise ValueError(f"{name} must be 0 < low < high, got {getattr(self, name)}")
        if not (self.t_end > 0 and math.isfinite(self.t_end)):
            raise ValueError(f"t_end must be > 0 s, got {self.t_end}")
        if int(self.n_fresh) < 0:
            raise ValueError(f"n_fresh must be >= 0, got {self.n_fresh}")
        if self.chunk_size is not None and int(self.chunk_size) < 1:
            raise ValueError(f"chunk_size must be >= 1, got {self.chunk_size}")

    @classmethod
    def quick_preview(cls, **changes: Any) -> StudySettings:
        """The coarse preview (``--quick``, a few minutes on 2 cores): a 3 x 3 grid over the same box; a 5 s
        horizon, so the slowest design (K = 0.1 N m/rad, theta_r = 0.5 pi, latching near 4.1 s) has no impulse
        sum or stabilization time (window truncated, not settled) while the other eight keep their 2 s window
        and settle (the flexible panels take up to ~2.3 s); the latch range narrowed to 1.5-2.5 s to match
        (latch + 2 s window + settling inside 5 s); no Sobol designs (the verification designs are the
        held-out set); small ASA/NSGA-II budgets; the T_s weight x1 and x4; one verified Pareto design
        besides the choices; one round."""
        opt = HierarchicalSettings(latch_range=(1.5, 2.5), asa_chains=8, asa_evaluations=400, population_size=24,
                                   generations=25, n_verify=1, max_rounds=1, ts_weight_factors=(1.0, 4.0))
        base = dict(grid=(3, 3), t_end=5.0, n_fresh=0, optimization=opt, chunk_size=9, quick=True)
        return cls(**(base | changes))

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["optimization"] = self.optimization.as_dict()
        return jsonable(d)

    def fingerprint(self) -> dict[str, Any]:
        """What a stored study must agree on to be reused: everything but the chunking."""
        return {k: v for k, v in self.as_dict().items() if k != "chunk_size"}


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(jsonable(obj), sort_keys=True).encode()).hexdigest()[:16]


def _write_json(path: Path, obj: Any) -> None:
    """``obj`` as indented JSON (NaN/inf as null), written atomically."""
    with atomic_open(path, "w") as fh:
        json.dump(jsonable(obj), fh, indent=1)


def _params_dict(params: Params) -> dict[str, Any]:
    return {f.name: jsonable(np.asarray(getattr(params, f.name)).tolist()) for f in dataclasses.fields(params)}


class Study:
    """The study in folder ``out``: every stage computed on first use, stored, and reused afterwards.

    ``progress`` shows progress bars; ``log`` receives one line per stage (e.g. ``print``).
    Raises :class:`ReproduceMismatchError` if ``out`` holds a study with other settings or parameters.
    """

    def __init__(self, out: str | os.PathLike, settings: StudySettings | None = None, params: Params | None = None,
                 progress: bool = True, log: Callable[[str], Any] | None = None):
        self.out = Path(out)
        self.settings = StudySettings() if settings is None else settings
        self.params = Params() if params is None else params
        self.progress = progress
        self.log = log or (lambda line: None)
        self._cache: dict[str, Any] = {}
        self._record = self._open_record()

    # -- bookkeeping ------------------------------------------------------------------------------------
    @property
    def record_path(self) -> Path:
        return self.out / "reproduce.json"

    def _open_record(self) -> dict[str, Any]:
        fp = _digest({"settings": self.settings.fingerprint(), "params": _params_dict(self.params)})
        if self.out.exists() and not self.out.is_dir():
            raise ReproduceMismatchError(f"{self.out} is a file, not a study folder; choose another --out")
        if self.record_path.exists():
            try:
                rec = json.loads(self.record_path.read_text())
                if not (isinstance(rec, dict) and isinstance(rec.get("stages"), dict)):
                    raise ValueError("not a study record")
            except (OSError, UnicodeDecodeError, ValueError) as e:
                raise ReproduceMismatchError(f"{self.record_path} is unreadable ({e}); delete the folder or use "
                                             "another --out") from None
            if rec.get("fingerprint") != fp:
                raise ReproduceMismatchError(
                    f"{self.out} holds a study run with other settings or parameters (quick = "
                    f"{rec.get('settings', {}).get('quick')}, grid = {rec.get('settings', {}).get('grid')}); "
                    "use another --out or delete the folder")
            return rec
        from . import __version__

        self.out.mkdir(parents=True, exist_ok=True)
        rec = {"kind": "jaxarray reproduce", "version": __version__, "fingerprint": fp,
               "settings": self.settings.as_dict(), "params": _params_dict(self.params), "stages": {}}
        self._write_record(rec)
        return rec

    def _write_record(self, rec: dict[str, Any] | None = None) -> None:
        _write_json(self.record_path, rec if rec is not None else self._record)

    def done(self, stage: str) -> bool:
        """Whether ``stage`` finished in this folder (now or in an earlier run)."""
        return bool(self._record["stages"].get(stage, {}).get("done"))

    def _stage(self, name: str, compute: Callable[[], Any], load: Callable[[], Any]) -> Any:
        if name in self._cache:
            return self._cache[name]
        if self.done(name):
            try:
                value = load()
                self._record["stages"][name]["reused"] = True
                self._cache[name] = value
                return value
            except (OSError, ValueError, KeyError, EOFError) as e:
                self.log(f"{name}: stored result unreadable ({e}); computing it again")
        start = time.perf_counter()
        self.log(f"{name}: running")
        value = compute()
        wall = time.perf_counter() - start
        self._record["stages"][name] = {"done": True, "wall_s": wall, "reused": False,
                                        "finished": datetime.datetime.now().isoformat(timespec="seconds")}
        self._write_record()
        self.log(f"{name}: done in {wall:.1f} s")
        self._cache[name] = value
        return value

    def config(self, system: str) -> Config:
        return Config(system=system, t_end=self.settings.t_end)

    # -- stages -------------------------------------------------------------------------------------------
    def sweep(self, system: str) -> SweepResult:
        """The grid sweep of ``system`` with time series (stage ``sweep_<system>``)."""
        from .design import design_grid
        from .sweeps import sweep

        s = self.settings
        where = self.out / "sweeps" / system

        def compute():
            designs = design_grid(s.stiffness_range, s.preload_range, s.grid)
            return sweep(self.params, designs, self.config(system), out=where, resume=True, series=True,
                         grid_shape=s.grid, chunk_size=s.chunk_size, progress=self.progress)

        return self._stage(f"sweep_{system}", compute, lambda: load_sweep(where))

    def ensemble(self) -> SweepResult:
        """Finding 3's ensemble (stage ``ensemble_rigid``): every rigid grid design once per member of
        :data:`jaxarray.findings.ENSEMBLE_PERTURBATIONS`, its K scaled by ``1 + eps`` (design-major)."""
        from .design import design_grid
        from .findings import ensemble_designs
        from .sweeps import sweep

        s = self.settings
        where = self.out / "ensemble" / "rigid"

        def compute():
            grid = design_grid(s.stiffness_range, s.preload_range, s.grid)
            k, t = ensemble_designs(np.asarray(grid.stiffness), np.asarray(grid.residual_preload))
            return sweep(self.params, Design(stiffness=k, residual_preload=t), self.config("rigid"), out=where,
                         resume=True, chunk_size=s.chunk_size, progress=self.progress)

        return self._stage("ensemble_rigid", compute, lambda: load_sweep(where))

    def fresh_designs(self) -> Design:
        """The ``n_fresh`` scrambled-Sobol designs (seed 2022) inside the box."""
        s = self.settings
        return sobol_designs(s.n_fresh, s.stiffness_range, s.preload_range, seed=2022)

    def fresh(self, system: str) -> SweepResult | None:
        """The held-out Sobol designs of ``system`` (stage ``fresh_<system>``; None if ``n_fresh`` is 0)."""
        from .sweeps import sweep

        if self.settings.n_fresh == 0:
            return None
        where = self.out / "fresh" / system
        return self._stage(f"fresh_{system}", lambda: sweep(self.params, self.fresh_designs(), self.config(system),
                                                            out=where, resume=True, progress=self.progress),
                           lambda: load_sweep(where))

    def optimization(self, system: str) -> Optimization:
        """The hierarchical optimization of ``system`` with verification (stage ``optimize_<system>``)."""
        where = self.out / "optimize" / system
        archive = where / "optimization_state.npz"

        def compute():
            result = self.sweep(system)
            reference = None
            if system == "rigid":
                reference = optimization_summary(self.optimization("flexible"))
            opt = optimize_design(result, self.settings.optimization, simulate=True, verify_dir=where / "verify",
                                  progress=self.progress, log=lambda line: self.log(f"optimize {system}: {line}"))
            save_optimization(where, opt, reference)
            save_optimization_archive(archive, opt)
            return opt

        def load():
            opt = load_optimization_archive(archive)
            expected = (system, self.config(system).joints, self.settings.optimization)
            if (opt.system, opt.joints, opt.settings) != expected:
                raise ArchiveError(f"{archive}: holds another optimization ({opt.system}/{opt.joints})")
            return opt

        return self._stage(f"optimize_{system}", compute, load)

    def surrogate_errors(self) -> dict[str, dict[str, dict[str, list[float]]]]:
        """Relative errors of each system's round-1 surrogates (stage ``surrogate_errors``): system -> test set
        ("leave-one-out", "Sobol", "verification") -> index -> errors at its designs."""
        path = self.out / "surrogate" / "errors.json"

        def compute():
            from .surrogate import design_inputs, relative_errors

            out: dict[str, Any] = {}
            for system in SYSTEMS:
                rd = self.optimization(system).rounds[0]
                sets: dict[str, dict[str, list[float]]] = {"leave-one-out": {}}
                for k, s in rd.surrogates.items():
                    y = _fit_targets(rd, k)
                    with np.errstate(divide="ignore", invalid="ignore"):
                        sets["leave-one-out"][k] = (np.abs(np.asarray(s.loo_errors)) / np.abs(y)).tolist()
                fresh = self.fresh(system)
                if fresh is not None:
                    x = design_inputs(fresh)
                    sets["Sobol"] = {k: relative_errors(s, x, fresh.indices[k]).tolist()
                                     for k, s in rd.surrogates.items()}
                if rd.verification is not None:
                    sets["verification"] = {k: np.asarray(v).tolist() for k, v in rd.verification.relative.items()}
                out[system] = sets
            path.parent.mkdir(parents=True, exist_ok=True)
            _write_json(path, out)
            return jsonable(out)

        return self._stage("surrogate_errors", compute, lambda: json.loads(path.read_text()))

    def findings(self) -> list[dict[str, Any]]:
        """Findings 1-8 of MODEL.md §6 with criterion, verdict and numbers (stage ``findings``)."""
        path = self.out / "findings.json"

        def compute():
            sweeps = {s: self.sweep(s) for s in SYSTEMS}
            optima = {}
            for s in SYSTEMS:
                opt = self.optimization(s)
                optima[s] = {"x": opt.choice.x, "lower": opt.lower, "upper": opt.upper}
            from .findings import ENSEMBLE_PERTURBATIONS, ensemble_median

            median = ensemble_median(self.ensemble().indices["max_contact_force"], len(ENSEMBLE_PERTURBATIONS))
            items = ([check(k, sweeps, fmax_median=median) for k in range(1, 8)]
                     + [check(8, sweeps, optima)])
            _write_json(path, items)
            return jsonable(items)

        return self._stage("findings", compute, lambda: json.loads(path.read_text()))

    def artifact(self, key: str) -> list[Path]:
        """Write one figure or table of :data:`ARTIFACTS` (computing the stages it needs); returns its files."""
        if key not in ARTIFACTS:
            raise ValueError(f"unknown artifact {key!r}; one of {', '.join(ARTIFACTS)}")
        return ARTIFACTS[key][1](self)

    def figures(self) -> dict[str, list[str]]:
        """Every artifact (stage ``figures``): key -> written files, relative to the folder."""
        path = self.out / "figures" / "index.json"

        def compute():
            written = {key: [str(p.relative_to(self.out)) for p in self.artifact(key)] for key in ARTIFACTS}
            _write_json(path, written)
            return written

        def load():
            written = json.loads(path.read_text())
            missing = [f for files in written.values() for f in files if not (self.out / f).exists()]
            if missing:
                raise OSError(f"{len(missing)} figure files missing, e.g. {missing[0]}")
            return written

        return self._stage("figures", compute, load)

    def report(self) -> Path:
        """``report.md`` and ``report.json`` (stage ``report``)."""
        path = self.out / "report.md"

        def compute():
            text, data = _report(self)
            with atomic_open(path, "w") as fh:
                fh.write(text)
            _write_json(self.out / "report.json", data)
            return path

        def load():
            if not path.exists():
                raise OSError(f"{path} is missing")
            return path

        return self._stage("report", compute, load)

    def stages(self) -> list[tuple[str, Callable[[], Any]]]:
        """(name, function) of every stage in run order."""
        out: list[tuple[str, Callable[[], Any]]] = [(f"sweep_{s}", lambda s=s: self.sweep(s)) for s in SYSTEMS]
        out.append(("ensemble_rigid", self.ensemble))
        if self.settings.n_fresh:
            out += [(f"fresh_{s}", lambda s=s: self.fresh(s)) for s in SYSTEMS]
        out += [(f"optimize_{s}", lambda s=s: self.optimization(s)) for s in SYSTEMS]
        out += [("surrogate_errors", self.surrogate_errors), ("findings", self.findings), ("figures", self.figures),
                ("report", self.report)]
        return out

    def run(self) -> Path:
        """Every stage (finished ones reused), with a progress bar over the stages; returns ``report.md``."""
        from tqdm.auto import tqdm

        start = time.perf_counter()
        stages = self.stages()
        with tqdm(total=len(stages), desc="reproduce", unit="stage", disable=not self.progress,
                  position=0) as bar:
            for name, fn in stages:
                bar.set_postfix_str(name + (" (stored)" if self.done(name) else ""))
                fn()
                bar.update()
        self._record["last_run_wall_s"] = time.perf_counter() - start
        self._write_record()
        return self.out / "report.md"


# ---------------------------------------------------------------------------------------------------------
# Figures and tables (seed Figs 8-19, Tables 2-4)
# ---------------------------------------------------------------------------------------------------------

def _sweeps(study: Study) -> dict[str, SweepResult]:
    return {s: study.sweep(s) for s in ("rigid", "flexible")}


def _fig_dir(study: Study) -> Path:
    return study.out / "figures"


def _fig08(study: Study) -> list[Path]:
    from .plots_study import plot_deployment_angles

    return plot_deployment_angles(_sweeps(study), study.settings.example_design, _fig_dir(study))


def _fig09(study: Study) -> list[Path]:
    from .plots_study import plot_contact_forces

    return plot_contact_forces(_sweeps(study), study.settings.example_design, _fig_dir(study))


def _surfaces(system: str, stem: str) -> Callable[[Study], list[Path]]:
    def make(study: Study) -> list[Path]:
        from .plots import plot_response_surfaces

        paths = plot_response_surfaces(study.sweep(system), _fig_dir(study) / system)
        overview = next(p for p in paths if p.stem == "surfaces")
        target = _fig_dir(study) / f"{stem}.png"
        target.write_bytes(overview.read_bytes())
        return [target] + paths

    return make


def _fig14(study: Study) -> list[Path]:
    from .plots import _figure_surface, _save

    return _save(_figure_surface(study.sweep("rigid"), "max_lock_torque"), _fig_dir(study),
                 "fig14_rigid_lock_torque_surface", ("png",))


def _series(quantity: str, stem: str, all_k: bool) -> Callable[[Study], list[Path]]:
    def make(study: Study) -> list[Path]:
        from .plots_study import plot_preload_series

        ks = study.settings.series_stiffness if all_k else study.settings.series_stiffness[:1]
        return plot_preload_series(_sweeps(study), quantity, ks, _fig_dir(study), stem)

    return make


def _errors(system: str, stem: str) -> Callable[[Study], list[Path]]:
    def make(study: Study) -> list[Path]:
        from .plots import plot_surrogate_errors

        sets = study.surrogate_errors()[system]
        labels = {"leave-one-out": "leave-one-out (training designs)", "Sobol": "held-out Sobol designs",
                  "verification": "verification designs (round 1)"}
        data = {labels[k]: {n: np.asarray(v, float) for n, v in d.items()} for k, d in sets.items()}
        return plot_surrogate_errors(data, _fig_dir(study), stem=stem,
                                     title=f"RBF surrogate errors, {system} system (dashed: 5 % and 15 %)")

    return make


def _region(system: str, stem: str) -> Callable[[Study], list[Path]]:
    def make(study: Study) -> list[Path]:
        from .plots import plot_feasible_region

        paths = plot_feasible_region(study.optimization(system), study.out / "optimize" / system)
        target = _fig_dir(study) / f"{stem}.png"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(paths[0].read_bytes())
        return [target]

    return make


def _table_optimum(system: str, stem: str) -> Callable[[Study], list[Path]]:
    def make(study: Study) -> list[Path]:
        opt = study.optimization(system)
        summary = optimization_summary(opt)
        sim = summary["optimum"]["simulated"] or {}
        rows = [["stiffness K [N m/rad]", opt.choice.x[0], None, None],
                ["residual preload theta_r [pi rad]", opt.choice.x[1], None, None]]
        for k in INDEX_NAMES:
            p, s = opt.choice.predicted[k], sim.get(k)
            rows.append([f"{k} [{INDEX_UNITS[k]}]", p, s, None if s in (None, 0) else abs(p - s) / abs(s)])
        d = study.out / "tables"
        d.mkdir(parents=True, exist_ok=True)
        csv = write_table(d / f"{stem}.csv", ["quantity", "surrogate", "simulation", "relative_error"], rows)
        md = d / f"{stem}.md"
        write_text(md, "\n".join(_optimum_table(summary)) + "\n")
        return [md, csv]

    return make


def _table4(study: Study) -> list[Path]:
    rigid = optimization_summary(study.optimization("rigid"))
    flexible = optimization_summary(study.optimization("flexible"))
    d = study.out / "tables"
    d.mkdir(parents=True, exist_ok=True)
    lines, rows, header = _redesign_table(rigid, flexible)
    md = d / "table4_rigid_redesign.md"
    write_text(md, "\n".join(lines) + "\n")
    return [md, write_table(d / "table4_rigid_redesign.csv", header, rows)]


def _extras(study: Study) -> list[Path]:
    """Beyond the seed's figures: both systems over the grid, Pareto fronts, verification, redesign (the
    feasible regions are Figs 18, 19)."""
    from .plots import plot_pareto_front, plot_redesign, plot_system_comparison, plot_verification

    paths = plot_system_comparison(_sweeps(study), _fig_dir(study) / "compare")
    flex = study.optimization("flexible")
    for system in SYSTEMS:
        opt, where = study.optimization(system), study.out / "optimize" / system
        ref = ("flexible optimum", flex.choice.x) if system == "rigid" else None
        paths += plot_pareto_front(opt, where) + plot_verification(opt, where) + plot_redesign(opt, where, ref)
    return paths


#: key -> (title, writer): the seed's figures and tables and our extras.
ARTIFACTS: dict[str, tuple[str, Callable[[Study], list[Path]]]] = {
    "fig08": ("Deployment angles of the panels, example design", _fig08),
    "fig09": ("Contact forces at the clearance joints, example design", _fig09),
    "fig10": ("Response surfaces of the evaluation indices, rigid system", _surfaces("rigid", "fig10_rigid_surfaces")),
    "fig11": ("Surrogate error analysis, rigid system", _errors("rigid", "fig11_rigid_surrogate_errors")),
    "fig12": ("Contact forces for different preloads", _series("contact_force_peak", "fig12_contact_force_series",
                                                                False)),
    "fig13": ("Lock torques for different preloads", _series("lock_torque", "fig13_lock_torque_series", False)),
    "fig14": ("Response surface of the maximum lock torque, rigid system", _fig14),
    "fig15": ("Cable-loop (CCL) torques for different preloads", _series("ccl_torque", "fig15_ccl_torque_series",
                                                                         True)),
    "fig16": ("Response surfaces of the evaluation indices, rigid-flexible system",
              _surfaces("flexible", "fig16_flexible_surfaces")),
    "fig17": ("Surrogate error analysis, rigid-flexible system",
              _errors("flexible", "fig17_flexible_surrogate_errors")),
    "fig18": ("Latch time in the feasible region, rigid system", _region("rigid", "fig18_rigid_feasible_region")),
    "fig19": ("Latch time in the feasible region, rigid-flexible system",
              _region("flexible", "fig19_flexible_feasible_region")),
    "table2": ("Multi-objective optimization result, rigid system", _table_optimum("rigid", "table2_rigid_optimum")),
    "table3": ("Multi-objective optimization result, rigid-flexible system",
               _table_optimum("flexible", "table3_flexible_optimum")),
    "table4": ("Redesign of the rigid system (T_s weight raised)", _table4),
    "extras": ("Both systems compared; Pareto fronts, verification and redesign figures", _extras),
}


# ---------------------------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------------------------

def _f(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{float(v):.{digits}g}"


def _pct(v: Any) -> str:
    return "–" if v is None or not math.isfinite(float(v)) else f"{100 * float(v):.1f} %"


def _optimum_table(summary: dict[str, Any]) -> list[str]:
    opt = summary["optimum"]
    sim = opt["simulated"] or {}
    lines = ["| quantity | surrogate | simulation | relative error |", "|---|---|---|---|",
             f"| K [N·m/rad] | {_f(opt['x'][0])} | | |", f"| θ_r [π rad] | {_f(opt['x'][1])} | | |"]
    for k in INDEX_NAMES:
        p, s = opt["predicted"].get(k), sim.get(k)
        err = None if (p is None or s in (None, 0)) else abs(p - s) / abs(s)
        lines.append(f"| {k} [{INDEX_UNITS[k]}] | {_f(p)} | {_f(s)} | {_pct(err)} |")
    return lines


def _redesign_table(rigid: dict[str, Any], flexible: dict[str, Any]):
    from .design import distance_between

    objectives = rigid["objectives"]
    ref = flexible["optimum"]["x"]
    header = (["ts_weight_factor", "stiffness [N m/rad]", "residual_preload [pi rad]"]
              + [f"surrogate_{k} [{INDEX_UNITS[k]}]" for k in objectives]
              + [f"simulation_{k} [{INDEX_UNITS[k]}]" for k in objectives] + ["distance_to_flexible_optimum [-]"])
    lines = ["| T_s weight × | K [N·m/rad] | θ_r [π rad] | " + " | ".join(
        f"{k} [{INDEX_UNITS[k]}] (surrogate / simulation)" for k in objectives)
             + " | distance to the flexible optimum |", "|---" * (4 + len(objectives)) + "|"]
    rows = []
    for c in rigid["rounds"][-1]["choices"]:
        s = c["simulated"] or {}
        dist = distance_between(c["x"], ref, rigid["lower"], rigid["upper"])
        rows.append([c["ts_factor"], *c["x"], *(c["predicted"][k] for k in objectives),
                     *(s.get(k) for k in objectives), dist])
        lines.append(f"| {_f(c['ts_factor'])} | {_f(c['x'][0])} | {_f(c['x'][1])} | "
                     + " | ".join(f"{_f(c['predicted'][k])} / {_f(s.get(k))}" for k in objectives)
                     + f" | {_f(dist, 3)} |")
    return lines, rows, header


_FIGURES_OF = {1: ("fig10", "fig16"), 2: ("fig10",), 3: ("fig10", "fig12", "fig15"), 4: ("fig14", "fig13"),
               5: ("fig10", "fig16"), 6: ("fig10", "fig16"), 7: ("fig10", "fig16"), 8: ("fig18", "fig19")}
_COMPARE_OF = {1: "latch_time", 5: "latch_time", 6: "stabilization_time", 7: "impulse_sum", 3: "max_contact_force",
               4: "max_lock_torque"}


def finding_sentence(item: dict[str, Any]) -> str:
    """The numbers behind one finding of :func:`jaxarray.findings.check`, in words."""
    n, k = item["numbers"], item["finding"]
    if k == 1:
        return ("latch time decreases between " + ", ".join(
            f"{_pct(n[s]['decreasing_pairs'])} of neighbouring {s} designs" for s in SYSTEMS)
            + "; the drop per θ_r step goes from " + ", ".join(
            f"{_f(n[s]['first_step_drop_s'], 3)} to {_f(n[s]['last_step_drop_s'], 3)} s ({s})" for s in SYSTEMS))
    if k == 2:
        return (f"rigid T_s: Spearman rank correlation {_f(n['spearman_K'], 2)} with K and "
                f"{_f(n['spearman_theta_r'], 2)} with θ_r; {_pct(n['decreasing_pairs'])} of neighbouring pairs "
                "decrease")
    if k == 3:
        return (f"rigid F_max ({n.get('statistic', 'single run')}) vs K·θ_r: Spearman {_f(n['spearman_torque'], 2)}; "
                "its maximum, "
                f"{_f(n['worst_F_max_N'])} N, is at K = {_f(n['worst_K'], 3)} N·m/rad, "
                f"θ_r = {_f(n['worst_theta_r_pi'], 3)}π; the CCL torque RMS "
                f"after latching there is {_f(n['ccl_rms_at_worst_Nm'], 3)} N·m (median over the grid "
                f"{_f(n['ccl_rms_median_Nm'], 3)} N·m)")
    if k == 4:
        return "; ".join(f"{s}: {_pct(n[s]['increasing_pairs'])} of neighbouring pairs increase, Spearman with "
                         f"K·θ_r {_f(n[s]['spearman_torque'], 2)}" for s in SYSTEMS)
    if k == 5:
        return (f"the flexible system latches earlier in {_pct(n['fraction_flexible_earlier'])} of the designs; "
                f"median T_l(flexible) − T_l(rigid) = {_f(n['median_difference_s'], 3)} s")
    if k == 6:
        return (f"median ratio T_s(flexible) / T_s(rigid) = {_f(n['median_ratio'], 3)} (smallest "
                f"{_f(n['min_ratio'], 3)}); medians {_f(n['flexible_median_s'], 3)} s vs "
                f"{_f(n['rigid_median_s'], 3)} s")
    if k == 7:
        rng = n.get("range") or [None, None]
        return (f"median ratio I_Σ(flexible) / I_Σ(rigid) = {_f(n['median_ratio'], 3)} (range {_f(rng[0], 3)}–"
                f"{_f(rng[1], 3)}); medians {_f(n['flexible_median_Ns'], 4)} vs {_f(n['rigid_median_Ns'], 4)} N·s")
    if k == 8:
        return (f"flexible optimum K = {_f(n['flexible_K'], 4)} N·m/rad, θ_r = {_f(n['flexible_theta_r_pi'], 4)}π; "
                f"rigid optimum K = {_f(n['rigid_K'], 4)} N·m/rad, θ_r = {_f(n['rigid_theta_r_pi'], 4)}π; "
                f"shifts flexible − rigid of {_f(n['K_shift_of_box'], 2)} (K) and {_f(n['theta_r_shift_of_box'], 2)} "
                "(θ_r) of the box")
    raise ValueError(k)


def _img(study: Study, key: str) -> str:
    files = [Path(f) for f in study.figures()[key] if f.endswith(".png")]
    return f"![{ARTIFACTS[key][0]}]({files[0].as_posix()})" if files else ""


def _error_rows(errors: dict[str, Any]) -> list[str]:
    sets = list(errors)
    lines = ["| index | " + " | ".join(f"{s} (median / max)" for s in sets) + " |", "|---" * (len(sets) + 1) + "|"]
    for name in INDEX_NAMES:
        cells = []
        for s in sets:
            e = np.asarray(errors[s].get(name, []), float)
            e = e[np.isfinite(e)]
            cells.append(f"{_pct(np.median(e))} / {_pct(np.max(e))} ({e.size})" if e.size else "–")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _report(study: Study) -> tuple[str, dict[str, Any]]:
    s = study.settings
    findings = study.findings()
    errors = study.surrogate_errors()
    opts = {sys: study.optimization(sys) for sys in SYSTEMS}
    summaries = {sys: optimization_summary(o) for sys, o in opts.items()}
    study.figures()
    rec = study._record
    walls = {k: v.get("wall_s", 0.0) for k, v in rec["stages"].items()}
    total = sum(walls.values())
    mode = "quick preview (--quick)" if s.quick else "full study"
    out = [f"# The study of Li et al. (2022) on the jaxarray model — {mode}", ""]
    if s.quick:
        out += ["> **Quick preview.** A coarse 3 × 3 grid, a shorter horizon and small optimizer budgets: the "
                "pipeline and every figure, not the study's numbers. Run `jaxarray reproduce --out DIR` (no "
                "`--quick`) for the seed's 5 × 5 study.", ""]
    out += [f"jaxarray {rec['version']}; {datetime.date.today().isoformat()}; {platform.platform()}, "
            f"{os.cpu_count()} CPU(s). Compute time of all stages: **{total:.0f} s** ({total / 60:.1f} min; per "
            "stage below).", "",
            "## Settings", "",
            f"- designs: {s.grid[0]} × {s.grid[1]} grid, K ∈ [{_f(s.stiffness_range[0])}, "
            f"{_f(s.stiffness_range[1])}] N·m/rad, θ_r ∈ [{_f(s.preload_range[0] / math.pi)}, "
            f"{_f(s.preload_range[1] / math.pi)}]π rad; {s.n_fresh} held-out Sobol designs per system",
            f"- simulation: t_end = {_f(s.t_end)} s, dt = {_f(Config().dt)} s, clearance joints, default parameters "
            "(MODEL.md §2) unless listed in `reproduce.json`",
            f"- optimization: latch range {s.optimization.latch_range[0]}–{s.optimization.latch_range[1]} s; "
            f"objectives {', '.join(s.optimization.objectives)} (weights {s.optimization.weights}); ASA "
            f"{s.optimization.asa_chains} chains × {s.optimization.asa_evaluations} evaluations; NSGA-II population "
            f"{s.optimization.population_size}, {s.optimization.generations} generations; {s.optimization.n_verify} "
            f"verified Pareto designs; tolerance {_pct(s.optimization.tolerance)}; at most {s.optimization.max_rounds} "
            "round(s)", ""]
    out += ["## Findings of the seed (MODEL.md §6) in our model", "",
            "| # | finding | holds here? | numbers | figures |", "|---|---|---|---|---|"]
    for item in findings:
        k = item["finding"]
        figs = ", ".join(f"Fig. {int(f[3:])}" for f in _FIGURES_OF[k])
        if k in _COMPARE_OF:
            figs += f", `figures/compare/compare_{_COMPARE_OF[k]}.png`"
        out.append(f"| {k} | {FINDINGS[k]} | {'**yes**' if item['holds'] else '**no**'} | "
                   f"{finding_sentence(item)} | {figs} |")
    out += ["", "Criteria (what \"holds\" means for each finding):", ""]
    out += [f"{item['finding']}. {item['criterion']}" for item in findings]
    out += ["", "## Deployment of the example design (Figs 8, 9)", "",
            f"The grid design nearest K = {_f(s.example_design[0])} N·m/rad, θ_r = "
            f"{_f(s.example_design[1] / math.pi)}π (seed §4.1); solid: rigid-flexible, dashed: rigid.", "",
            _img(study, "fig08"), "", _img(study, "fig09"), ""]
    out += ["## Response surfaces (Figs 10, 14, 16)", "", _img(study, "fig10"), "", _img(study, "fig14"), "",
            _img(study, "fig16"), ""]
    out += ["## Series over the residual preload (Figs 12, 13, 15)", "", _img(study, "fig12"), "",
            _img(study, "fig13"), "", _img(study, "fig15"), ""]
    out += ["## Surrogates and their errors (Figs 11, 17)", "",
            "Relative errors |s − y| / |y| of the round-1 RBF surrogates (the sweep's designs less gross errors): "
            "leave-one-out at the training designs; at held-out Sobol designs; at the verification designs "
            "(simulated after the optimization, not used in the fit). The seed accepts 15 %.", ""]
    for sys in ("rigid", "flexible"):
        out += [f"**{sys} system**", ""] + _error_rows(errors[sys]) + [""]
    out += [_img(study, "fig11"), "", _img(study, "fig17"), ""]
    out += ["## Hierarchical optimization (Figs 18, 19; Tables 2, 3, 4)", ""]
    for sys, title, fig in (("rigid", "Table 2 — rigid system", "fig18"),
                            ("flexible", "Table 3 — rigid-flexible system", "fig19")):
        sm = summaries[sys]
        final = sm["rounds"][-1]
        v = final["verification"]
        out += [f"### {title}", "",
                f"{sm['rounds_used']} round(s); {len(final['pareto_front']['x'])} Pareto design(s); feasible share "
                f"of the box {_pct(final['feasible_region']['grid_fraction'])}; verification: largest scaled error "
                f"{_pct(v['max_error']) if v else '–'} — "
                f"{'accepted' if sm['converged'] else 'not within the tolerance'}.", ""]
        out += _optimum_table(sm) + ["", _img(study, fig), ""]
    lines, _, _ = _redesign_table(summaries["rigid"], summaries["flexible"])
    out += ["### Table 4 — redesign of the rigid system", "",
            "The rigid system's weighted choice as the weight of T_s is raised (seed: the rigid optimum moves "
            "toward the rigid-flexible one; distances in the box normalized to [0, 1]²).", ""] + lines + [""]
    out += ["More figures: `figures/compare/` (both systems over the grid), `optimize/<system>/` (Pareto front, "
            "verification parity, redesign path; CSV tables and `optimization.json`).", ""]
    out += ["## Stages and wall time", "", "| stage | wall time [s] | this run |", "|---|---|---|"]
    for name, _fn in study.stages():
        st = rec["stages"].get(name, {})
        out.append(f"| {name} | {_f(st.get('wall_s'), 4)} | {'reused' if st.get('reused') else 'computed'} |")
    out += ["", "Files: `reproduce.json` (settings, parameters, stage times), `findings.json`, `report.json`, "
            "`sweeps/<system>/` (`results.npz`, `indices.csv`), `tables/*.csv`.", ""]
    data = {"settings": s.as_dict(), "findings": findings, "surrogate_errors": errors, "optima": {
        sys: sm["optimum"] for sys, sm in summaries.items()}, "stage_wall_s": walls, "total_wall_s": total}
    return "\n".join(out), data


# ---------------------------------------------------------------------------------------------------------
# One artifact from the command line (experiments/figNN_*.py)
# ---------------------------------------------------------------------------------------------------------

def run_artifact(key: str, argv: Sequence[str] | None = None) -> int:
    """Command line of one ``experiments/`` script: computes (or reuses) the stages that ``key`` needs in
    ``--out`` and writes it. ``--quick`` uses the coarse preview settings."""
    import argparse
    import sys

    from tqdm.auto import tqdm

    ap = argparse.ArgumentParser(description=f"{ARTIFACTS[key][0]} (seed analog; part of `jaxarray reproduce`).")
    ap.add_argument("--out", default="experiments/output/study", help="study folder, shared with `jaxarray reproduce`"
                    " (default: %(default)s)")
    ap.add_argument("--quick", action="store_true", help="coarse preview: 3 x 3 grid, 5 s, small budgets")
    ap.add_argument("--quiet", action="store_true", help="no progress bars or stage lines")
    args = ap.parse_args(argv)
    settings = StudySettings.quick_preview() if args.quick else StudySettings()
    log = None if args.quiet else (lambda line: tqdm.write(f"{key}: {line}", file=sys.stderr))
    try:
        study = Study(args.out, settings, progress=not args.quiet, log=log)
    except ReproduceMismatchError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for path in study.artifact(key):
        print(path)
    return 0
