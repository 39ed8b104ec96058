"""Saving and loading one run (``.npz`` arrays plus a JSON ``meta`` entry).

With the sweep module, this is the only part of the package that touches the disk.

Arrays (leading axis: output samples n; h hinges, j joints, l cable loops), SI units:
``t`` [s]; ``theta`` (n, h) and ``theta1``, ``theta2``, ... (one per hinge) [rad]; ``psi`` (n, h)
chord angles [rad]; ``phi`` hub angle [rad]; ``contact_force`` and ``contact_force_peak`` (n, j)
[N]; ``impulse`` (n, j) [N s]; ``lock_torque`` and ``lock_torque_peak`` (n, h) [N m];
``ccl_torque`` (n, l) [N m]; ``energy`` [J]; ``latch_time`` (h,) [s] (NaN: never engaged);
``failed`` (bool); ``failure_time`` [s] (NaN: did not fail); ``newton_correction`` [m].

``meta`` is a JSON string: ``version`` (``jaxarray.__version__``), ``params`` (every
:class:`~jaxarray.Params` field), ``design``, ``config`` (every :class:`~jaxarray.Config` field)
and ``indices`` (:meth:`~jaxarray.Indices.as_dict`; NaN written as null).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from .config import Config
from .indices import Indices
from .params import Design, Params
from .simulate import Result

__all__ = ["save_run", "load_run", "run_meta", "jsonable"]

_SERIES = ("t", "psi", "phi", "contact_force", "contact_force_peak", "impulse", "lock_torque",
           "lock_torque_peak", "ccl_torque", "energy", "latch_time", "failed", "failure_time",
           "newton_correction")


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
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def load_run(path: str | os.PathLike) -> dict[str, Any]:
    """Read a file written by :func:`save_run`: a dict of numpy arrays, with ``meta`` parsed to a dict."""
    with np.load(Path(path), allow_pickle=False) as data:
        out: dict[str, Any] = {name: data[name] for name in data.files if name != "meta"}
        out["meta"] = json.loads(str(data["meta"])) if "meta" in data.files else {}
    return out
