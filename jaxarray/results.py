"""Saving and loading runs and sweeps (``.npz`` arrays plus a JSON ``meta`` entry), and CSV export.

With the sweep module, this is the only part of the package that touches the disk.

One run (:func:`save_run`, :func:`load_run`):

Arrays (leading axis: output samples n; h hinges, j joints, l cable loops), SI units:
``t`` [s]; ``theta`` (n, h) and ``theta1``, ``theta2``, ... (one per hinge) [rad]; ``psi`` (n, h)
chord angles [rad]; ``phi`` hub angle [rad]; ``contact_force`` and ``contact_force_peak`` (n, j)
[N]; ``impulse`` (n, j) [N s]; ``lock_torque`` and ``lock_torque_peak`` (n, h) [N m];
``ccl_torque`` (n, l) [N m]; ``energy`` [J]; ``latch_time`` (h,) [s] (NaN: never engaged);
``failed`` (bool); ``failure_time`` [s] (NaN: did not fail); ``newton_correction`` [m].

``meta`` is a JSON string: ``version`` (``jaxarray.__version__``), ``params`` (every
:class:`~jaxarray.Params` field), ``design``, ``config`` (every :class:`~jaxarray.Config` field)
and ``indices`` (:meth:`~jaxarray.Indices.as_dict`; NaN written as null).

A sweep of N designs (:func:`save_sweep`, :func:`load_sweep`, :func:`write_csv`), ``results.npz``:
``stiffness``, ``residual_preload`` (N,) and ``param_<name>`` for every per-design parameter;
the indices ``latch_time`` [s], ``stabilization_time`` [s], ``max_contact_force`` [N],
``impulse_sum`` [N s], ``max_lock_torque`` [N m] (N,), NaN where the value does not exist;
``status`` (N,) bit set (1 failed, 2 not latched, 4 not settled, 8 impulse window truncated);
``failure_time`` [s], ``hinge_latch_time`` (N, h) [s], ``newton_iterations``, ``newton_correction``;
optionally ``series_t`` (n,) and ``series_<name>`` (N, n, ...) time series. ``meta`` (JSON):
``version``, ``config``, ``params`` (shared values; per-design fields as lists), ``varied``,
``grid_shape``, ``units``, ``status_bits`` and the sweep's ``run`` information.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .config import Config
from .indices import FAILED, INDEX_NAMES, INDEX_UNITS, STATUS_MESSAGES, Indices, describe_status
from .params import Design, InvalidParameterError, Params
from .simulate import Result

__all__ = ["ResultsFileError", "save_run", "load_run", "run_meta", "jsonable", "SweepResult", "save_sweep",
           "load_sweep", "write_csv", "atomic_open", "write_text", "save_figure", "INDEX_NAMES", "INDEX_UNITS",
           "SERIES_NAMES", "PER_DESIGN_NAMES", "save_optimization",
           "optimization_summary", "optimization_markdown", "write_table"]

#: Per-design run information a sweep stores besides the indices.
PER_DESIGN_NAMES = ("status", "failure_time", "hinge_latch_time", "newton_iterations", "newton_correction")
#: Time series a sweep can keep per design (``t`` is shared).
SERIES_NAMES = ("t", "theta", "psi", "contact_force_peak", "impulse", "lock_torque", "ccl_torque", "energy")

_SERIES = ("t", "psi", "phi", "contact_force", "contact_force_peak", "impulse", "lock_torque",
           "lock_torque_peak", "ccl_torque", "energy", "latch_time", "failed", "failure_time",
           "newton_correction", "q")


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", **kwargs):
    """Write through a temporary file beside ``path`` that replaces ``path`` only when the block
    completes, so an interrupted write never leaves a half-written file under the real name."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable (not possible on every platform)
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return Path(path)


def save_figure(fig: Any, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Save a matplotlib figure to ``path`` atomically, in the format its suffix names."""
    path = Path(path)
    with atomic_open(path) as fh:
        fig.savefig(fh, format=path.suffix.lstrip(".") or "png", dpi=dpi)
    return path


def jsonable(value: Any) -> Any:
    """``value`` as plain JSON types: arrays become (nested) lists, NaN and inf become None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (str, bool)) or value is None:
        return value
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    arr = np.asarray(value)
    if arr.dtype == bool:
        return arr.tolist()
    if np.issubdtype(arr.dtype, np.integer):
        return arr.tolist()
    if np.issubdtype(arr.dtype, np.floating):
        return jsonable(arr.astype(float).tolist()) if arr.ndim else jsonable(float(arr))
    return jsonable(arr.tolist())


def _design_dict(design: Design) -> dict[str, float]:
    return {"stiffness": float(np.asarray(design.stiffness)),
            "residual_preload": float(np.asarray(design.residual_preload))}


def run_meta(params: Params, design: Design, config: Config, indices: Indices | dict | None) -> dict:
    """The metadata of a run as a JSON-ready dict (version, params, design, config, indices)."""
    from . import __version__

    if isinstance(indices, Indices):
        indices = indices.as_dict()
    return jsonable({
        "version": __version__,
        "params": params.as_dict(),
        "design": _design_dict(design),
        "config": dataclasses.asdict(config),
        "indices": indices,
    })


def save_run(path: str | os.PathLike, result: Result, indices: Indices | dict | None, params: Params,
             design: Design, config: Config) -> Path:
    """Write one run to ``path`` (an ``.npz`` file, written to exactly that name; parent folders
    are created). Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {name: np.asarray(getattr(result, name)) for name in _SERIES}
    theta = np.asarray(result.theta)
    arrays["theta"] = theta
    for i in range(theta.shape[-1]):
        arrays[f"theta{i + 1}"] = theta[..., i]
    meta = run_meta(params, design, config, indices)
    arrays["meta"] = np.array(json.dumps(meta, allow_nan=False))
    with atomic_open(path) as fh:
        np.savez_compressed(fh, **arrays)
    return path


def load_run(path: str | os.PathLike) -> dict[str, Any]:
    """Read a file written by :func:`save_run`: a dict of numpy arrays, with ``meta`` parsed to a dict.
    Raises :class:`ResultsFileError` naming the file if it cannot be read."""
    try:
        with np.load(Path(path), allow_pickle=False) as data:
            out: dict[str, Any] = {name: data[name] for name in data.files if name != "meta"}
            out["meta"] = json.loads(str(data["meta"])) if "meta" in data.files else {}
    except Exception as e:  # noqa: BLE001 - see load_sweep
        raise ResultsFileError(f"{path}: not a readable jaxarray run ({type(e).__name__}: {e})") from None
    if not isinstance(out["meta"], dict):
        raise ResultsFileError(f"{path}: its meta is not a JSON object")
    return out


@dataclasses.dataclass
class SweepResult:
    """The outcome of :func:`jaxarray.sweeps.sweep` (numpy arrays; N designs).

    designs: ``stiffness`` [N m/rad] and ``residual_preload`` [rad], (N,) each. varied: per-design
    values of other Params fields. indices: :data:`INDEX_NAMES` -> (N,) (NaN: does not exist; see
    ``status``). series: optional time series (``t`` (n,), others (N, n, ...)). params: the
    parameters (per-design fields batched); config: the static configuration; grid_shape: (n_K,
    n_theta) for a grid sweep; meta: run information (devices, chunking, wall time).
    """

    designs: dict[str, np.ndarray]
    varied: dict[str, np.ndarray]
    indices: dict[str, np.ndarray]
    status: np.ndarray
    failure_time: np.ndarray
    hinge_latch_time: np.ndarray
    newton_iterations: np.ndarray
    newton_correction: np.ndarray
    params: Params
    config: Config
    series: dict[str, np.ndarray] | None = None
    grid_shape: tuple[int, int] | None = None
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.status.shape[0])

    @property
    def failed(self) -> np.ndarray:
        """True where the run diverged."""
        return (self.status & FAILED) != 0

    def rows(self) -> list[dict[str, Any]]:
        """One dict per design: design values, per-design parameters, indices, status and its reasons."""
        out = []
        for i in range(len(self)):
            row: dict[str, Any] = {"design": i, "stiffness": float(self.designs["stiffness"][i]),
                                   "residual_preload": float(self.designs["residual_preload"][i]),
                                   "residual_preload_pi": float(self.designs["residual_preload"][i] / math.pi)}
            for name, v in self.varied.items():
                row[name] = jsonable(v[i])
            for name in INDEX_NAMES:
                row[name] = jsonable(float(self.indices[name][i]))
            row["status"] = int(self.status[i])
            row["status_text"] = "; ".join(describe_status(int(self.status[i]))) or "ok"
            row["failure_time"] = jsonable(float(self.failure_time[i]))
            out.append(row)
        return out

    def grid(self, name: str) -> np.ndarray:
        """Index ``name`` reshaped to ``grid_shape`` (n_K, n_theta)."""
        if self.grid_shape is None:
            raise ValueError("this sweep is not a (K, theta_r) grid")
        return np.asarray(self.indices[name]).reshape(self.grid_shape)


def _sweep_meta(result: SweepResult) -> dict:
    from . import __version__

    return jsonable({
        "kind": "jaxarray sweep",
        "version": __version__,
        "n_designs": len(result),
        "config": dataclasses.asdict(result.config),
        "params": result.params.as_dict(),
        "varied": sorted(result.varied),
        "grid_shape": list(result.grid_shape) if result.grid_shape else None,
        "units": {"stiffness": "N m/rad", "residual_preload": "rad", **INDEX_UNITS},
        "status_bits": {str(bit): msg for bit, msg in STATUS_MESSAGES.items()},
        "series": sorted(result.series) if result.series else [],
        "run": result.meta,
    })


def save_sweep(path: str | os.PathLike, result: SweepResult) -> Path:
    """Write a sweep to one self-describing ``.npz`` file (atomically); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, np.ndarray] = {k: np.asarray(v) for k, v in result.designs.items()}
    arrays.update({f"param_{k}": np.asarray(v) for k, v in result.varied.items()})
    arrays.update({k: np.asarray(v) for k, v in result.indices.items()})
    for name in PER_DESIGN_NAMES:
        arrays[name] = np.asarray(getattr(result, name))
    for name, v in (result.series or {}).items():
        arrays[f"series_{name}"] = np.asarray(v)
    arrays["meta"] = np.array(json.dumps(_sweep_meta(result), allow_nan=False))
    with atomic_open(path) as fh:
        np.savez_compressed(fh, **arrays)
    return path


class ResultsFileError(InvalidParameterError):
    """A results file that is missing, damaged, or not what it claims to be (the message names it)."""


def load_sweep(path: str | os.PathLike) -> SweepResult:
    """Read a sweep written by :func:`save_sweep` (a ``results.npz`` file or the sweep's folder).
    Raises :class:`ResultsFileError` naming the file if it is missing, damaged or not a sweep."""
    path = Path(path)
    if path.is_dir():
        path = path / "results.npz"
    try:
        return _load_sweep(path)
    except ResultsFileError:
        raise
    except FileNotFoundError:
        raise ResultsFileError(f"{path}: no such file") from None
    except Exception as e:  # noqa: BLE001 - a damaged file can fail in any of numpy's, zipfile's or json's ways
        raise ResultsFileError(f"{path}: not a readable jaxarray sweep ({type(e).__name__}: {e})") from None


def _load_sweep(path: Path) -> SweepResult:
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        if not isinstance(meta, dict) or meta.get("kind") != "jaxarray sweep":
            raise ResultsFileError(f"{path} is not a jaxarray sweep results file")
        arrays = {name: data[name] for name in data.files if name != "meta"}
    varied = {k[6:]: v for k, v in arrays.items() if k.startswith("param_")}
    params_dict = dict(meta["params"])
    fields = {f.name: f for f in dataclasses.fields(Params)}
    values = {}
    for name, v in params_dict.items():
        if name in varied:
            values[name] = varied[name]
        elif isinstance(v, list):
            values[name] = tuple(float(x) for x in v)
        elif name in fields:
            values[name] = float(v)
    series = {k[7:]: v for k, v in arrays.items() if k.startswith("series_")} or None
    return SweepResult(
        designs={"stiffness": arrays["stiffness"], "residual_preload": arrays["residual_preload"]},
        varied=varied, indices={name: arrays[name] for name in INDEX_NAMES},
        **{name: arrays[name] for name in PER_DESIGN_NAMES},
        params=Params(**values), config=Config(**meta["config"]), series=series,
        grid_shape=tuple(meta["grid_shape"]) if meta.get("grid_shape") else None, meta=meta.get("run", {}),
    )


def write_csv(path: str | os.PathLike, result: SweepResult) -> Path:
    """The indices table, one row per design (units in the header; empty cell = does not exist)."""
    path = Path(path)
    rows = result.rows()
    units = {"stiffness": "N m/rad", "residual_preload": "rad", "residual_preload_pi": "pi rad",
             "failure_time": "s", **INDEX_UNITS}
    header = list(rows[0])
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([f"{h} [{units[h]}]" if h in units else h for h in header])
        for row in rows:
            w.writerow(["" if row[h] is None else row[h] for h in header])
    return path


# ---------------------------------------------------------------------------------------------------------
# Hierarchical optimization (jaxarray.optimize.hierarchical.Optimization)
# ---------------------------------------------------------------------------------------------------------

_X_NAMES = ("stiffness", "residual_preload_pi")
_X_UNITS = {"stiffness": "N m/rad", "residual_preload_pi": "pi rad"}


def write_table(path: str | os.PathLike, header: list[str], rows: list[list[Any]]) -> Path:
    """A CSV table written atomically; None, NaN and inf become empty cells."""
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow(["" if (v is None or (isinstance(v, float) and not math.isfinite(v))) else v for v in row])
    return path


def _head(name: str) -> str:
    unit = INDEX_UNITS.get(name) or _X_UNITS.get(name)
    return f"{name} [{unit}]" if unit else name


def optimization_summary(opt: Any) -> dict[str, Any]:
    """JSON-ready record of an :class:`~jaxarray.optimize.hierarchical.Optimization` (every round)."""
    from . import __version__

    rounds = []
    for rd in opt.rounds:
        v = rd.verification
        rounds.append({
            "round": rd.number,
            "training_designs": len(rd.data),
            "rejected": {str(i): reasons for i, reasons in rd.rejected.items()},
            "rejected_designs": [rd.data.x[i].tolist() for i in rd.rejected],
            "surrogates": {k: {"width": float(s.width), "regularization": float(s.regularization),
                               "loo_max_relative": float(np.nanmax(np.abs(np.asarray(s.loo_errors))
                                                                   / np.maximum(np.abs(_fit_targets(rd, k)), 1e-300)))}
                           for k, s in rd.surrogates.items()},
            "feasible_region": {"latch_range": list(rd.region.latch_range), "lower": rd.region.lower,
                                "upper": rd.region.upper, "grid_fraction": rd.region.grid_fraction,
                                "asa_coverage": rd.region.coverage, "asa_samples": int(len(rd.region.feasible)),
                                "asa_feasible": int(rd.region.feasible.sum())},
            "pareto_front": {"x": rd.front.x, "f": rd.front.f, "latch_time": rd.front.latch_time},
            "choices": [{"ts_factor": c.ts_factor, "weights": list(c.weights), "x": c.x, "predicted": c.predicted,
                         "simulated": _simulated_at(rd, c.x)}
                        for c in rd.choices],
            "verification": None if v is None else {
                "x": v.x, "role": v.role, "predicted": v.predicted, "simulated": v.simulated,
                "relative": v.relative, "scaled": v.scaled, "status": v.status, "checked": list(v.checked),
                "max_error": v.max_error},
        })
    return jsonable({
        "kind": "jaxarray optimization", "version": __version__, "system": opt.system, "joints": opt.joints,
        "design_variables": {n: _X_UNITS[n] for n in _X_NAMES}, "lower": opt.lower, "upper": opt.upper,
        "settings": opt.settings.as_dict(), "objectives": list(opt.settings.objectives), "units": INDEX_UNITS,
        "converged": opt.converged, "rounds_used": len(opt.rounds), "rounds": rounds,
        "optimum": {"x": opt.choice.x, "predicted": opt.choice.predicted,
                    "simulated": _simulated_at(opt.final, opt.choice.x)},
    })


def _fit_targets(rd: Any, name: str) -> np.ndarray:
    keep = np.ones(len(rd.data), bool)
    keep[list(rd.rejected)] = False
    keep &= (rd.data.status & FAILED) == 0
    y = rd.data.y[name][keep]
    return y[np.isfinite(y)]


def _simulated_at(rd: Any, x: np.ndarray) -> dict[str, float] | None:
    v = rd.verification
    if v is None:
        return None
    i = int(np.argmin(np.linalg.norm(v.x - np.asarray(x), axis=1)))
    if not np.allclose(v.x[i], x, rtol=0, atol=1e-12):
        return None
    return {k: float(v.simulated[k][i]) for k in INDEX_NAMES}


def save_optimization(path: str | os.PathLike, opt: Any, reference: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write an optimization's files into the folder ``path``; return them by role.

    ``optimization.json`` (:func:`optimization_summary`); ``optimum.csv`` (Table 2/3 analog: each
    quantity at the chosen design, surrogate vs simulation); ``redesign.csv`` (Table 4 analog: the choice
    for each T_s weight factor, with its distance to ``reference``'s optimum when given, ``reference``
    being another system's ``optimization.json``); ``pareto_front.csv``; ``verification.csv`` (every
    round); ``feasible_samples.csv`` (layer-1 ASA samples of the final round); ``tables.md``.
    """
    from .design import distance_between

    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    summary = optimization_summary(opt)
    files: dict[str, Path] = {}
    with atomic_open(path / "optimization.json", "w") as fh:
        json.dump(summary, fh, indent=1)
    files["json"] = path / "optimization.json"
    rd = opt.final
    objectives = list(opt.settings.objectives)
    sim = summary["optimum"]["simulated"] or {}
    rows = [[_head(n), opt.choice.x[i], "", ""] for i, n in enumerate(_X_NAMES)]
    for k in INDEX_NAMES:
        p, s = opt.choice.predicted[k], sim.get(k)
        rows.append([_head(k), p, s, None if s in (None, 0) else abs(p - s) / abs(s)])
    files["optimum"] = write_table(path / "optimum.csv", ["quantity", "surrogate", "simulation", "relative_error"],
                                   rows)

    ref_x = None if reference is None else np.asarray(reference["optimum"]["x"], float)
    rows = []
    for c in rd.choices:
        s = _simulated_at(rd, c.x) or {}
        dist = None if ref_x is None else distance_between(c.x, ref_x, opt.lower, opt.upper)
        rows.append([c.ts_factor, *c.weights, *c.x, *(c.predicted[k] for k in objectives),
                     *(s.get(k) for k in objectives), dist])
    header = (["ts_weight_factor"] + [f"weight_{k}" for k in objectives] + [_head(n) for n in _X_NAMES]
              + [f"surrogate_{_head(k)}" for k in objectives] + [f"simulation_{_head(k)}" for k in objectives]
              + ["distance_to_reference_optimum [-]"])
    files["redesign"] = write_table(path / "redesign.csv", header, rows)

    files["pareto"] = write_table(path / "pareto_front.csv",
                           [_head(n) for n in _X_NAMES] + [_head(k) for k in objectives] + ["surrogate_latch_time [s]"],
                           [[*x, *f, t] for x, f, t in zip(rd.front.x, rd.front.f, rd.front.latch_time, strict=True)])
    rows = []
    for r in opt.rounds:
        v = r.verification
        if v is None:
            continue
        for i in range(len(v.x)):
            vals = [val for k in INDEX_NAMES for val in (v.predicted[k][i], v.simulated[k][i], v.relative[k][i])]
            rows.append([r.number, v.role[i], *v.x[i], int(v.status[i]), *vals])
    header = (["round", "role"] + [_head(n) for n in _X_NAMES] + ["status"]
              + [f"{p}_{_head(k)}" for k in INDEX_NAMES for p in ("surrogate", "simulation", "relerr")])
    files["verification"] = write_table(path / "verification.csv", header, rows)
    files["samples"] = write_table(path / "feasible_samples.csv",
                            [_head(n) for n in _X_NAMES] + ["surrogate_latch_time [s]", "feasible"],
                            [[*x, t, int(f)] for x, t, f in zip(rd.region.samples, rd.region.latch_time,
                                                                 rd.region.feasible, strict=True)])
    with atomic_open(path / "tables.md", "w") as fh:
        fh.write(optimization_markdown(summary, reference))
    files["markdown"] = path / "tables.md"
    return files


def _fmt(v: Any, digits: int = 4) -> str:
    if v is None:
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(v)
    return f"{float(v):.{digits}g}"


def optimization_markdown(summary: dict[str, Any], reference: dict[str, Any] | None = None) -> str:
    """Markdown tables of an :func:`optimization_summary`: the optimum (Tables 2/3), the T_s-weight
    redesign (Table 4; distance to ``reference``'s optimum when given), the verification rounds."""
    from .design import distance_between

    system, objectives = summary["system"], summary["objectives"]
    final = summary["rounds"][-1]
    out = [f"# Hierarchical optimization: {system} system ({summary['joints']} joints)", ""]
    reg = final["feasible_region"]
    out += [f"Latch range {reg['latch_range'][0]}–{reg['latch_range'][1]} s; objectives "
            f"{', '.join(objectives)}; {summary['rounds_used']} round(s); surrogate verified within "
            f"{summary['settings']['tolerance']:.0%}: {'yes' if summary['converged'] else 'no'}.", ""]
    out += [f"Layer 1 (ASA): feasible share of the design box {reg['grid_fraction']:.1%}; "
            f"{reg['asa_feasible']} of {reg['asa_samples']} ASA samples feasible, covering "
            f"{reg['asa_coverage']:.0%} of the feasible cells; region K ∈ [{_fmt(reg['lower'][0])}, "
            f"{_fmt(reg['upper'][0])}] N m/rad, θ_r ∈ [{_fmt(reg['lower'][1])}, {_fmt(reg['upper'][1])}] π.", ""]
    out += [f"Layer 2 (NSGA-II): {len(final['pareto_front']['x'])} distinct Pareto design(s).", ""]
    opt = summary["optimum"]
    sim = opt["simulated"] or {}
    out += ["## Optimal design (weighted choice)", "", "| quantity | surrogate | simulation | relative error |",
            "|---|---|---|---|",
            f"| K [N m/rad] | {_fmt(opt['x'][0])} | | |", f"| θ_r [π rad] | {_fmt(opt['x'][1])} | | |"]
    for k in INDEX_NAMES:
        p, s = opt["predicted"].get(k), sim.get(k)
        err = None if (p is None or s in (None, 0)) else abs(p - s) / abs(s)
        out.append(f"| {_head(k)} | {_fmt(p)} | {_fmt(s)} | {'–' if err is None else f'{err:.1%}'} |")
    out += ["", "## Redesign: weight of the stabilization time raised", ""]
    ref = "" if reference is None else f" | distance to the {reference['system']} optimum"
    out += ["| T_s weight factor | weights | K [N m/rad] | θ_r [π] | " + " | ".join(
        f"{k} (sur./sim.)" for k in objectives) + ref + " |", "|---" * (4 + len(objectives) + bool(reference)) + "|"]
    for c in final["choices"]:
        s = c["simulated"] or {}
        cells = [_fmt(c["ts_factor"]), "/".join(f"{w:.2f}" for w in c["weights"]), _fmt(c["x"][0]), _fmt(c["x"][1])]
        cells += [f"{_fmt(c['predicted'][k])} / {_fmt(s.get(k))}" for k in objectives]
        if reference is not None:
            cells.append(_fmt(distance_between(c["x"], reference["optimum"]["x"], summary["lower"],
                                               summary["upper"]), 3))
        out.append("| " + " | ".join(cells) + " |")
    out += ["", "## Verification of the surrogates (full-model re-simulation)", "",
            "| round | designs | largest scaled error | " + " | ".join(f"max rel. err. {k}" for k in
                                                                        dict.fromkeys(["latch_time"] + objectives))
            + " |", "|---" * (3 + len(dict.fromkeys(["latch_time"] + objectives))) + "|"]
    for r in summary["rounds"]:
        vv = r["verification"]
        if vv is None:
            continue
        errs = []
        for k in dict.fromkeys(["latch_time"] + objectives):
            e = [x for x in vv["relative"][k] if x is not None]
            errs.append(f"{max(e):.1%}" if e else "–")
        me = vv["max_error"]
        me = "–" if me is None else f"{me:.1%}"
        out.append(f"| {r['round']} | {len(vv['x'])} | {me} | " + " | ".join(errs) + " |")
    return "\n".join(out) + "\n"
