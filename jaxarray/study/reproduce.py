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
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..config import Config
from ..design import (
    ENSEMBLE_PERTURBATIONS,
    PRELOAD_RANGE,
    STIFFNESS_RANGE,
    design_grid,
    ensemble_designs,
    ensemble_median,
    sobol_designs,
)
from ..findings import check
from ..optimize.archive import ArchiveError, load_optimization_archive, save_optimization_archive
from ..optimize.hierarchical import HierarchicalSettings, Optimization, optimize_design, verification_simulator
from ..optimize.report import fit_targets, optimization_summary, save_optimization
from ..params import Design, Params
from ..results import SweepResult, jsonable, load_sweep, write_json, write_text
from ..surrogate import design_inputs, relative_errors
from ..sweeps import sweep
from .artifacts import ARTIFACTS, SYSTEMS
from .report import study_report

__all__ = ["StudySettings", "Study", "STAGES", "ReproduceMismatchError"]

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
    chunking it was started with); pad_to_chunk: pad the held-out and verification stages to chunk_size, so
    that they run the program compiled for the ensemble / the first of them instead of compiling their own
    sizes (pays where compiling costs more than simulating the padding: short horizons, as in the tests;
    not part of the fingerprint either); quick: the coarse preview; rigid_verify_members: runs per verified
    design of the rigid system (:attr:`HierarchicalSettings.verify_members` there; default all five of
    :data:`jaxarray.design.ENSEMBLE_PERTURBATIONS`, the ensemble of finding 3): its impact peaks are chaotic, so its
    verification and refinement use each index's median over them; the flexible system's, whose indices are not
    chaotic, takes ``optimization.verify_members``.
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
    pad_to_chunk: bool = False
    quick: bool = False
    rigid_verify_members: int = len(ENSEMBLE_PERTURBATIONS)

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
        if self.pad_to_chunk and self.chunk_size is None:
            raise ValueError("pad_to_chunk needs a chunk_size")
        self.optimization_settings("rigid")  # refuses a rigid_verify_members the optimization does not take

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

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudySettings:
        """The settings :meth:`as_dict` wrote (e.g. ``reproduce.json``'s ``settings``)."""
        names = {f.name for f in dataclasses.fields(cls)}
        if unknown := set(data) - names:
            raise ValueError(f"unknown study settings {sorted(unknown)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        if "optimization" in values:
            values["optimization"] = HierarchicalSettings.from_dict(values["optimization"])
        return cls(**values)

    def optimization_settings(self, system: str) -> HierarchicalSettings:
        """The hierarchical optimization's settings for ``system`` (the rigid one with ``rigid_verify_members``)."""
        if system == "rigid":
            return dataclasses.replace(self.optimization, verify_members=self.rigid_verify_members)
        return self.optimization

    @property
    def stage_chunk_size(self) -> int | None:
        """The chunk the held-out and verification stages pad to (None: each compiles its own size)."""
        return self.chunk_size if self.pad_to_chunk else None

    def fingerprint(self) -> dict[str, Any]:
        """What a stored study must agree on to be reused: everything but the chunking."""
        return {k: v for k, v in self.as_dict().items() if k not in ("chunk_size", "pad_to_chunk")}


def _digest(obj: Any) -> str:
    return hashlib.sha256(json.dumps(jsonable(obj), sort_keys=True).encode()).hexdigest()[:16]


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

    @classmethod
    def open(cls, out: str | os.PathLike, progress: bool = True, log: Callable[[str], Any] | None = None) -> Study:
        """The study stored in ``out``, with the settings and parameters its ``reproduce.json`` records.
        Raises :class:`ReproduceMismatchError` if there is none or it cannot be read."""
        path = Path(out) / "reproduce.json"
        try:
            rec = json.loads(path.read_text())
            settings = StudySettings.from_dict(rec["settings"])
            params = Params.from_dict(rec["params"])
        except FileNotFoundError:
            raise ReproduceMismatchError(f"{out} holds no study (no reproduce.json)") from None
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ReproduceMismatchError(f"{path} is unreadable ({e})") from None
        return cls(out, settings, params, progress=progress, log=log)

    # -- bookkeeping ------------------------------------------------------------------------------------
    @property
    def record(self) -> dict[str, Any]:
        """The study's record (``reproduce.json``): settings, parameters, version and each stage's state."""
        return self._record

    @property
    def record_path(self) -> Path:
        return self.out / "reproduce.json"

    def _open_record(self) -> dict[str, Any]:
        fp = _digest({"settings": self.settings.fingerprint(), "params": self.params.as_dict()})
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
        self.out.mkdir(parents=True, exist_ok=True)
        rec = {"kind": "jaxarray reproduce", "version": __version__, "fingerprint": fp,
               "settings": self.settings.as_dict(), "params": self.params.as_dict(), "stages": {}}
        self._write_record(rec)
        return rec

    def _write_record(self, rec: dict[str, Any] | None = None) -> None:
        write_json(self.record_path, rec if rec is not None else self._record)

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
        s = self.settings
        where = self.out / "sweeps" / system

        def compute():
            designs = design_grid(s.stiffness_range, s.preload_range, s.grid)
            return sweep(self.params, designs, self.config(system), out=where, resume=True, series=True,
                         grid_shape=s.grid, chunk_size=s.chunk_size, progress=self.progress)

        return self._stage(f"sweep_{system}", compute, lambda: load_sweep(where))

    def ensemble(self) -> SweepResult:
        """Finding 3's ensemble (stage ``ensemble_rigid``): every rigid grid design once per member of
        :data:`jaxarray.design.ENSEMBLE_PERTURBATIONS`, its K scaled by ``1 + eps`` (design-major)."""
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
        if self.settings.n_fresh == 0:
            return None
        where = self.out / "fresh" / system
        chunk = self.settings.stage_chunk_size
        return self._stage(f"fresh_{system}", lambda: sweep(self.params, self.fresh_designs(), self.config(system),
                                                            out=where, resume=True, progress=self.progress,
                                                            chunk_size=chunk, pad=chunk is not None),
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
            s = self.settings
            simulate = verification_simulator(result, where / "verify", self.progress, chunk_size=s.stage_chunk_size)
            opt = optimize_design(result, s.optimization_settings(system), simulate=simulate, progress=self.progress,
                                  log=lambda line: self.log(f"optimize {system}: {line}"))
            save_optimization(where, opt, reference)
            save_optimization_archive(archive, opt)
            return opt

        def load():
            opt = load_optimization_archive(archive)
            expected = (system, self.config(system).joints, self.settings.optimization_settings(system))
            if (opt.system, opt.joints, opt.settings) != expected:
                raise ArchiveError(f"{archive}: holds another optimization ({opt.system}/{opt.joints})")
            return opt

        return self._stage(f"optimize_{system}", compute, load)

    def surrogate_errors(self) -> dict[str, dict[str, dict[str, list[float]]]]:
        """Relative errors of each system's round-1 surrogates (stage ``surrogate_errors``): system -> test set
        ("leave-one-out", "Sobol", "verification") -> index -> errors at its designs."""
        path = self.out / "surrogate" / "errors.json"

        def compute():
            out: dict[str, Any] = {}
            for system in SYSTEMS:
                rd = self.optimization(system).rounds[0]
                sets: dict[str, dict[str, list[float]]] = {"leave-one-out": {}}
                for k, s in rd.surrogates.items():
                    y = fit_targets(rd, k)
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
            write_json(path, out)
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
            median = ensemble_median(self.ensemble().indices["max_contact_force"], len(ENSEMBLE_PERTURBATIONS))
            items = ([check(k, sweeps, fmax_median=median) for k in range(1, 8)]
                     + [check(8, sweeps, optima)])
            write_json(path, items)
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
            write_json(path, written)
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
            text, data = study_report(self)
            write_text(path, text)
            write_json(self.out / "report.json", data)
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


