"""Run and sweep files (``.npz`` arrays plus a JSON ``meta`` entry), CSV export, and the package's one
set of writers: every file jaxarray writes goes through :func:`atomic_open` (a temporary file, fsync,
rename), via :func:`write_json`, :func:`write_table`, :func:`write_text` or :func:`save_figure`.

One run (:func:`save_run`, :func:`load_run`):

Arrays (leading axis: output samples n; h hinges, j joints, l cable loops), SI units:
``t`` [s]; ``theta`` (n, h) and ``theta1``, ``theta2``, ... (one per hinge) [rad]; ``psi`` (n, h)
chord angles [rad]; ``phi`` hub angle [rad]; ``contact_force`` and ``contact_force_peak`` (n, j)
[N]; ``impulse`` (n, j) [N s]; ``lock_torque`` and ``lock_torque_peak`` (n, h) [N m];
``ccl_torque`` (n, l) [N m]; ``energy`` [J]; ``angular_momentum`` about the origin [kg m^2/s];
``latch_time`` (h,) [s] (NaN: never engaged);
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

from ._version import __version__
from .config import Config
from .indices import FAILED, INDEX_NAMES, INDEX_UNITS, STATUS_MESSAGES, Indices, describe_status
from .params import Design, InvalidParameterError, Params
from .simulate import Result

__all__ = ["ResultsFileError", "save_run", "load_run", "run_meta", "jsonable", "SweepResult", "save_sweep",
           "load_sweep", "write_csv", "write_table", "write_json", "write_text", "write_bytes", "save_figure",
           "atomic_open", "atomic_path",
           "SERIES_NAMES", "PER_DESIGN_NAMES"]

#: Per-design run information a sweep stores besides the indices.
PER_DESIGN_NAMES = ("status", "failure_time", "hinge_latch_time", "newton_iterations", "newton_correction")
#: Time series a sweep can keep per design (``t`` is shared).
SERIES_NAMES = ("t", "theta", "psi", "contact_force_peak", "impulse", "lock_torque", "ccl_torque", "energy")

_SERIES = ("t", "psi", "phi", "contact_force", "contact_force_peak", "impulse", "lock_torque",
           "lock_torque_peak", "ccl_torque", "energy", "angular_momentum", "latch_time", "failed", "failure_time",
           "newton_correction", "q")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """A temporary path beside ``path`` (same suffix, so writers that read the format from it work) that
    replaces ``path`` only when the block completes: the file is fsync'd, renamed, and the rename made
    durable; a failed block removes it. So an interrupted write never leaves a half-written file under the
    real name."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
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


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", **kwargs):
    """:func:`atomic_path` for a writer that wants an open file: the file object of the temporary."""
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_open(path) as fh:
        fh.write(data)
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
    fields = {f.name for f in dataclasses.fields(Params)}
    params = Params.from_dict({k: v for k, v in meta["params"].items() if k in fields and k not in varied})
    params = params.replace(**{k: v for k, v in varied.items() if k in fields})
    series = {k[7:]: v for k, v in arrays.items() if k.startswith("series_")} or None
    return SweepResult(
        designs={"stiffness": arrays["stiffness"], "residual_preload": arrays["residual_preload"]},
        varied=varied, indices={name: arrays[name] for name in INDEX_NAMES},
        **{name: arrays[name] for name in PER_DESIGN_NAMES},
        params=params, config=Config(**meta["config"]), series=series,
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


def write_table(path: str | os.PathLike, header: list[str], rows: list[list[Any]]) -> Path:
    """A CSV table written atomically; None, NaN and inf become empty cells."""
    path = Path(path)
    with atomic_open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for row in rows:
            w.writerow(["" if (v is None or (isinstance(v, float) and not math.isfinite(v))) else v for v in row])
    return path


def write_json(path: str | os.PathLike, obj: Any, indent: int | None = 1) -> Path:
    """``obj`` as JSON (:func:`jsonable` first: arrays as lists, NaN and inf as null), written atomically."""
    with atomic_open(path, "w", encoding="utf-8") as fh:
        json.dump(jsonable(obj), fh, indent=indent, allow_nan=False)
    return Path(path)
