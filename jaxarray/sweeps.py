"""Design sweeps (``jaxarray.sweep``): ``simulate`` + indices vmapped in chunks, sharded over JAX devices.

A sweep evaluates N designs (any mix of (K, theta_r) and per-design values of any
:class:`~jaxarray.Params` field) in chunks of a fixed size, so one program is compiled per
configuration and memory stays bounded. Each chunk is split over the devices of a 1-D mesh by
``jax.shard_map`` (each device runs its own vmapped share; no collectives), so the same code runs
on one CPU, on several forced host devices (``XLA_FLAGS=--xla_force_host_platform_device_count=N``),
on a GPU, and on several processes or hosts after ``jax.distributed.initialize()``
(:func:`jaxarray.multihost.initialize`; ``jaxarray sweep --coordinator/--distributed``). There every
process runs the same sweep over the global mesh of all processes' devices: inputs are global arrays built
with ``jax.make_array_from_callback``, outputs are gathered with ``process_allgather``, and only process 0
touches the output folder; what it reads there (manifest, stored chunks) and whether its writes succeed
are shared with the others (:mod:`jaxarray.multihost`), so that every process takes the same path and an
error on one process is raised on all of them.

With an output folder the sweep is resumable: each finished chunk is written at once (atomically)
to ``DIR/chunks/``; a rerun with ``resume=True`` loads them and computes only the rest. At the end
the folder holds ``results.npz`` (self-describing; :func:`~jaxarray.results.load_sweep`) and
``indices.csv``. Folder layout::

    DIR/sweep.json            manifest: version, config, params, designs' fingerprint, chunking
    DIR/designs.npz           the designs and per-design parameter values
    DIR/chunks/chunk_00003.npz  indices (and optionally series) of designs [3c, 4c)
    DIR/results.npz, DIR/indices.csv   written when every chunk is done
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from jaxtyping import ArrayLike

from ._version import __version__
from .config import Config, warn_undamped_contact
from .indices import FAILED, compute_indices
from .multihost import gather_strings, is_process_zero, on_process_zero, share
from .params import FIELD_NDIM, Design, InvalidParameterError, Params, validate_design, validate_params
from .results import (
    INDEX_NAMES,
    PER_DESIGN_NAMES,
    SERIES_NAMES,
    SweepResult,
    atomic_open,
    jsonable,
    save_sweep,
    write_csv,
)
from .simulate import simulate_unchecked

__all__ = ["sweep", "sweep_indices", "expand", "batched_fields", "describe_progress", "SweepMismatchError",
           "DamagedChunkWarning"]



class SweepMismatchError(ValueError):
    """The output folder holds a different sweep (other designs, parameters or configuration)."""


def expand(designs: Design, params: Params, name: str, values: ArrayLike) -> tuple[Design, Params]:
    """Every design with every value of the Params field ``name`` (design-major): returns designs
    and params batched over ``len(designs) * len(values)``. Already-batched fields are repeated."""
    if name not in FIELD_NDIM:
        raise InvalidParameterError(f"{name!r} is not a Params field (see `jaxarray params`)")
    n = _n_designs(designs)
    values = np.asarray(values, float)
    if values.ndim != FIELD_NDIM[name] + 1:
        raise InvalidParameterError(f"values of {name} must have shape (m,) + the field's shape; got {values.shape}")
    m = values.shape[0]
    rep = lambda x: np.repeat(np.asarray(x, float), m, axis=0)  # noqa: E731
    new_designs = Design(stiffness=rep(designs.stiffness), residual_preload=rep(designs.residual_preload))
    changes = {f: rep(getattr(params, f)) for f in batched_fields(params, n)}
    changes[name] = np.tile(values, (n,) + (1,) * (values.ndim - 1))
    return new_designs, params.replace(**changes)


def batched_fields(params: Params, n: int) -> list[str]:
    """Names of the Params fields that carry one value per design (a leading axis of length n)."""
    out = []
    for name, ndim in FIELD_NDIM.items():
        shape = np.shape(getattr(params, name))
        if len(shape) == ndim + 1:
            if shape[0] != n:
                raise InvalidParameterError(
                    f"{name} has {shape[0]} per-design values but the sweep has {n} designs")
            out.append(name)
        elif len(shape) != ndim:
            raise InvalidParameterError(f"{name} has shape {shape}; expected {ndim}-d (shared) or "
                                        f"{ndim + 1}-d (one value per design)")
    return out


def _n_designs(designs: Design) -> int:
    k, t = np.shape(designs.stiffness), np.shape(designs.residual_preload)
    if len(k) != 1 or k != t:
        raise InvalidParameterError(
            f"designs need 1-d stiffness and residual_preload arrays of one length; got shapes {k} and {t}")
    return k[0]


#: The time series a chunk program returns (SERIES_NAMES but the sample times, which every design shares).
_KERNEL_SERIES = tuple(name for name in SERIES_NAMES if name != "t")


@functools.lru_cache(maxsize=16)
def _kernel(config: Config, batched: tuple[str, ...], devices: tuple) -> Callable:
    """The jitted chunk function for one configuration, set of batched fields and device set. It returns the time
    series too, kept or not (``sweep``'s ``series=False`` drops them before the host gathers them), so one compiled
    program serves both settings, at about twice the device memory per design of the indices alone (1.30 against
    0.59 MiB for 8 s, flexible; ``benchmarks/results/sweep_memory.json``)."""
    def one(params: Params, design: Design) -> dict:
        r = simulate_unchecked(params, design, config)
        ind = compute_indices(r, params, config)
        out = {name: getattr(ind, name) for name in INDEX_NAMES}
        out.update(status=ind.status, failure_time=r.failure_time, hinge_latch_time=r.latch_time,
                   newton_iterations=r.newton_iterations, newton_correction=r.newton_correction)
        out.update({name: getattr(r, name) for name in _KERNEL_SERIES})
        return out

    axes = Params(**{f: (0 if f in batched else None) for f in FIELD_NDIM})
    fn = jax.vmap(one, in_axes=(axes, 0))
    if len(devices) > 1:
        mesh = Mesh(np.array(devices), ("d",))
        specs = Params(**{f: (PartitionSpec("d") if f in batched else PartitionSpec()) for f in FIELD_NDIM})
        fn = jax.shard_map(fn, mesh=mesh, in_specs=(specs, PartitionSpec("d")), out_specs=PartitionSpec("d"),
                           check_vma=False)
    return jax.jit(fn)


def _tick(bar, stop: threading.Event, every: float = 1.0) -> None:
    while not stop.wait(every):
        bar.refresh()


def _fingerprint(designs: dict[str, np.ndarray], params: Params, config: Config, series: bool) -> str:
    h = hashlib.sha256()
    h.update(json.dumps({"config": dataclasses.asdict(config), "series": series,
                         "params": jsonable(params.as_dict())}, sort_keys=True).encode())
    for name in sorted(designs):
        h.update(name.encode())
        h.update(np.ascontiguousarray(designs[name], dtype=np.float64).tobytes())
    return h.hexdigest()


def _atomic_savez(path: Path, **arrays) -> None:
    with atomic_open(path) as fh:
        np.savez(fh, **arrays)


def _chunk_path(out: Path, k: int) -> Path:
    return out / "chunks" / f"chunk_{k:05d}.npz"


class DamagedChunkWarning(UserWarning):
    """A stored chunk was unreadable or belongs to another sweep; it is simulated again."""


def _read_chunk(out: Path, k: int, fp: str, lo: int, hi: int, series: bool) -> dict[str, np.ndarray] | None:
    """Chunk ``k`` of the sweep ``fp`` if it is stored, readable, and holds exactly designs ``lo..hi-1``
    of this sweep with every expected result; None (and a :class:`DamagedChunkWarning` when a file is
    there) otherwise."""
    path = _chunk_path(out, k)
    if not path.exists():
        return None
    names = INDEX_NAMES + PER_DESIGN_NAMES + (tuple(n for n in SERIES_NAMES if n != "t") if series else ())
    try:
        with np.load(path, allow_pickle=False) as data:
            files = set(data.files)
            if "chunk_fingerprint" not in files or str(data["chunk_fingerprint"]) != fp:
                raise ValueError("it belongs to another sweep")
            if not np.array_equal(data["design_index"], np.arange(lo, hi)):
                raise ValueError(f"it does not hold designs {lo}-{hi - 1}")
            if missing := [n for n in names if n not in files]:
                raise ValueError(f"it lacks {missing}")
            chunk = {n: data[n] for n in names}
        if any(v.shape[:1] != (hi - lo,) for v in chunk.values()):
            raise ValueError(f"its arrays do not hold {hi - lo} designs")
    except Exception as e:  # noqa: BLE001 - any unreadable file (BadZipFile, EOFError, ValueError, OSError, ...)
        warnings.warn(f"{path}: not used ({type(e).__name__}: {e}); simulating its designs again",
                      DamagedChunkWarning, stacklevel=3)
        return None
    return chunk


def _global(x: np.ndarray, sharding: NamedSharding | None):
    if sharding is None:
        return x
    return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])


def _gather(tree):
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        tree = multihost_utils.process_allgather(tree, tiled=True)
    return jax.tree_util.tree_map(np.asarray, tree)


def sweep(params: Params, designs: Design, config: Config | None = None, *, out: str | os.PathLike | None = None,
          resume: bool = False, chunk_size: int | None = None, series: bool = False,
          devices: Sequence[Any] | None = None, progress: bool = True,
          on_chunk: Callable[[int, int], None] | None = None,
          grid_shape: tuple[int, int] | None = None, pad: bool = False) -> SweepResult:
    """Simulate every design and compute its indices.

    params: shared values, or per-design values for any field (a leading axis of length N; see
    :func:`expand`). designs: a :class:`Design` of 1-d arrays of length N (see :func:`design_grid`).
    out: folder for the chunk checkpoints and final files (None: in memory only). resume: continue
    a sweep in ``out`` (the same designs, params and config are required). chunk_size: designs per
    compiled call (rounded up to a multiple of the device count; default 25 per device, at most N
    rounded up); the last chunk is padded. pad: keep chunk_size even where it exceeds N (the one chunk is
    padded), so that sweeps of fewer designs reuse the program compiled for that chunk size. series: also
    keep each design's time series
    (theta, psi, contact_force_peak, lock_torque, ccl_torque, ... at the output interval).
    devices: the devices to shard over (default: all of ``jax.devices()``). on_chunk(k, n_chunks)
    is called after chunk k is stored. grid_shape: the (n_K, n_theta) shape of a
    :func:`design_grid` sweep, recorded for the response-surface plots.

    Designs that fail (diverged, never latched, did not settle) keep NaN indices and their status
    bits; the other designs are unaffected. Ctrl-C (KeyboardInterrupt) stops after the stored
    chunks; nothing stored is lost.
    """
    config = Config() if config is None else config
    try:  # every check before any work; several processes first agree that they run one and the same sweep
        n, batched, devices, chunk_size, fp, design_arrays, varied = _checked(
            params, designs, config, chunk_size, devices, series, grid_shape, pad)
        token = json.dumps([fp, [d.id for d in devices], chunk_size, out is None, bool(resume)])
        error = None
    except Exception as e:  # noqa: BLE001 - re-raised below, after the other processes know
        token, error = f"error: {type(e).__name__}: {' '.join(str(e).split())}", e
    _same_sweep_everywhere(token, error)
    nd = len(devices)

    out_dir = None if out is None else Path(out)
    if out_dir is not None:  # process 0 prepares or checks the folder; every process gets its chunk size
        chunk_size = on_process_zero(lambda: _prepare_folder(
            out_dir, resume, fp, chunk_size, n, config, params, design_arrays, varied, series, grid_shape),
            errors=(SweepMismatchError,))
    n_chunks = -(-n // chunk_size)
    kernel = _kernel(config, batched, devices)
    sharding = NamedSharding(Mesh(np.array(devices), ("d",)), PartitionSpec("d")) if nd > 1 else None

    store: dict[int, dict[str, np.ndarray]] = {}
    if out_dir is not None:
        if is_process_zero():
            for k in range(n_chunks):
                chunk = _read_chunk(out_dir, k, fp, k * chunk_size, min((k + 1) * chunk_size, n), series)
                if chunk is not None:
                    store[k] = chunk
        if jax.process_count() > 1:  # the other processes get process 0's chunks (the folder is not theirs)
            done = share({"done": np.array(sorted(store), np.int64)})["done"]
            for k in done.tolist():
                store[k] = share(store.get(k))

    from tqdm.auto import tqdm

    where = f"{nd} device(s)" + (f" of {jax.process_count()} processes" if jax.process_count() > 1 else "")
    bar = tqdm(total=n_chunks, initial=len(store), unit="chunk", disable=not progress or not is_process_zero(),
               desc=f"sweep {config.system}/{config.joints} ({n} designs, {chunk_size}/chunk, {where})")
    failed = sum(int(np.sum((c["status"] & FAILED) != 0)) for c in store.values())
    start = time.perf_counter()
    ticking = threading.Event()
    if not bar.disable:  # keep the elapsed time moving while a chunk runs (chunks take minutes)
        threading.Thread(target=_tick, args=(bar, ticking), daemon=True).start()
    shared = {f: getattr(params, f) for f in FIELD_NDIM if f not in batched}
    try:
        for k in range(n_chunks):
            if k in store:
                continue
            lo, hi = k * chunk_size, min((k + 1) * chunk_size, n)
            idx = np.minimum(np.arange(lo, lo + chunk_size), n - 1)  # pad with the last design
            p = Params(**shared, **{f: _global(varied[f][idx], sharding) for f in batched})
            d = Design(stiffness=_global(design_arrays["stiffness"][idx], sharding),
                       residual_preload=_global(design_arrays["residual_preload"][idx], sharding))
            res = kernel(p, d)
            res = _gather(res if series else {name: v for name, v in res.items() if name not in _KERNEL_SERIES})
            res = {name: v[: hi - lo] for name, v in res.items()}
            store[k] = res
            if out_dir is not None:
                on_process_zero(lambda k=k, lo=lo, hi=hi, res=res: _atomic_savez(
                    _chunk_path(out_dir, k), **res, chunk_fingerprint=np.asarray(fp), design_index=np.arange(lo, hi)))
            failed += int(np.sum((res["status"] & FAILED) != 0))
            bar.set_postfix(failed=failed)
            bar.update(1)
            if on_chunk is not None:
                on_chunk(k, n_chunks)
    finally:
        ticking.set()
        bar.close()
    wall = time.perf_counter() - start

    merged = {name: np.concatenate([store[k][name] for k in range(n_chunks)]) for name in store[0]}
    t = np.arange(config.n_outputs + 1) * (config.steps_per_output * config.dt) if series else None
    result = SweepResult(
        designs=design_arrays, varied=varied,
        indices={name: merged[name] for name in INDEX_NAMES},
        **{name: merged[name] for name in PER_DESIGN_NAMES},
        series=({"t": t} | {name: merged[name] for name in SERIES_NAMES if name != "t"}) if series else None,
        params=params, config=config, grid_shape=grid_shape,
        meta={"n_devices": nd, "n_processes": jax.process_count(), "chunk_size": chunk_size, "n_chunks": n_chunks,
              "wall_time_s": wall, "fingerprint": fp},
    )
    if out_dir is not None:
        on_process_zero(lambda: _write_results(out_dir, result))
    return result


def _checked(params: Params, designs: Design, config: Config, chunk_size: int | None,
             devices: Sequence[Any] | None, series: bool, grid_shape: tuple[int, int] | None,
             pad: bool = False) -> tuple:
    """The checks of :func:`sweep` before any work; returns (n, batched, devices, chunk_size, fingerprint,
    design arrays, varied arrays)."""
    n = _n_designs(designs)
    if n == 0:
        raise InvalidParameterError("the sweep has no designs")
    batched = tuple(batched_fields(params, n))
    validate_params(params, n_hinges=config.n_panels)
    validate_design(designs)
    warn_undamped_contact(config, params)
    if grid_shape is not None and math.prod(grid_shape) != n:
        raise InvalidParameterError(f"grid_shape = {grid_shape!r} does not match the {n} designs")
    devices = tuple(jax.devices() if devices is None else devices)
    if not devices:
        raise InvalidParameterError("devices is empty")
    if jax.process_count() > 1 and {d.process_index for d in devices} != set(range(jax.process_count())):
        raise InvalidParameterError(
            f"devices span processes {sorted({d.process_index for d in devices})}, but every one of the "
            f"{jax.process_count()} processes must contribute devices (default: jax.devices(), all of them)")
    nd = len(devices)
    if chunk_size is None:
        chunk_size = min(25 * nd, -(-n // nd) * nd)
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise InvalidParameterError(f"chunk_size = {chunk_size!r} must be an integer >= 1")
    chunk_size = -(-chunk_size // nd) * nd
    if not pad:
        chunk_size = min(chunk_size, -(-n // nd) * nd)  # never more designs than the sweep has

    design_arrays = {"stiffness": np.asarray(designs.stiffness, float),
                     "residual_preload": np.asarray(designs.residual_preload, float)}
    varied = {f: np.asarray(getattr(params, f), float) for f in batched}
    fp = _fingerprint(design_arrays | {f"param_{k}": v for k, v in varied.items()}, params, config, series)
    return n, batched, devices, chunk_size, fp, design_arrays, varied


def _same_sweep_everywhere(token: str, error: BaseException | None) -> None:
    """Raise ``error`` if there is one; with several processes, first make sure each one knows whether
    any refused the sweep or differs from process 0 (then every process raises)."""
    tokens = gather_strings(token)
    if error is not None:
        raise error
    if bad := [i for i, t in enumerate(tokens) if t.startswith("error: ")]:
        raise InvalidParameterError(f"process {bad[0]} refused the sweep ({tokens[bad[0]][7:]})")
    if differ := [i for i, t in enumerate(tokens) if t != tokens[0]]:
        raise InvalidParameterError(
            f"process(es) {differ} do not run the sweep process 0 runs (other designs, parameters, config, "
            "series setting, chunk size, devices, output or resume option); give every process the same ones")


def _write_results(out: Path, result: SweepResult) -> None:
    save_sweep(out / "results.npz", result)
    write_csv(out / "indices.csv", result)


def _prepare_folder(out: Path, resume: bool, fp: str, chunk_size: int, n: int, config: Config, params: Params,
                    designs: dict, varied: dict, series: bool, grid_shape) -> int:
    """Create the folder's manifest, or check it against this sweep when resuming; returns the chunk size.
    Run by process 0 only (:func:`~jaxarray.multihost.on_process_zero`)."""
    manifest = out / "sweep.json"
    if manifest.exists():
        try:
            old = json.loads(manifest.read_text())
            if not isinstance(old, dict) or not isinstance(old.get("chunk_size"), int):
                raise ValueError("not a sweep manifest")
        except (OSError, UnicodeDecodeError, ValueError) as e:
            raise SweepMismatchError(f"{manifest} is unreadable ({e}); delete the folder or choose another") from None
        if not resume:
            raise SweepMismatchError(f"{out} already holds a sweep; resume it (resume=True, --resume) "
                                     "or choose another folder")
        if old.get("fingerprint") != fp:
            raise SweepMismatchError(
                f"{out} holds a different sweep (designs, parameters, config or series setting differ); "
                "use the same options to resume, or another folder")
        return int(old["chunk_size"])
    chunks = out / "chunks"
    if not resume and chunks.is_dir() and any(chunks.iterdir()):
        raise SweepMismatchError(f"{out} holds chunks of a sweep but no sweep.json; empty the folder, or resume "
                                 "(resume=True, --resume) to keep the chunks that belong to this sweep")
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    _atomic_savez(out / "designs.npz", **designs, **{f"param_{k}": v for k, v in varied.items()})
    with atomic_open(manifest, "w") as fh:
        json.dump(jsonable({
            "version": __version__, "fingerprint": fp, "n_designs": n, "chunk_size": chunk_size,
            "series": series, "grid_shape": list(grid_shape) if grid_shape else None,
            "config": dataclasses.asdict(config), "params": params.as_dict(),
            "varied": sorted(varied),
        }), fh, indent=1)
    return chunk_size


def describe_progress(out: str | os.PathLike) -> dict[str, int]:
    """How many chunks of the sweep in ``out`` are stored, of how many."""
    manifest = json.loads((Path(out) / "sweep.json").read_text())
    n_chunks = -(-int(manifest["n_designs"]) // int(manifest["chunk_size"]))
    done = sum(_chunk_path(Path(out), k).exists() for k in range(n_chunks))
    return {"done": done, "total": n_chunks}


def sweep_indices(params: Params, designs: Design, config: Config, *, out: str | os.PathLike | None = None,
                  chunk_size: int | None = None, pad: bool = False,
                  progress: bool = False) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The indices (name -> (N,)) and status bits (N,) of a :func:`sweep` without time series, resumable in
    ``out`` when given: the simulator the optimizers call for their verification and sampling batches."""
    r = sweep(params, designs, config, out=out, resume=out is not None, series=False, chunk_size=chunk_size,
              pad=pad, progress=progress)
    return {k: np.asarray(r.indices[k], float) for k in INDEX_NAMES}, np.asarray(r.status, int)
