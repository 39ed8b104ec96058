"""Several processes (``jax.distributed``): starting the runtime, and keeping the processes in step.

Every process of a multi-process sweep runs the same code, and only process 0 touches the output folder.
What process 0 finds or does there (the manifest's chunk size, the stored chunks, a failed write) reaches
the other processes through :func:`share` and :func:`on_process_zero`, so that every process takes the
same path: an error on process 0 is raised on every process instead of leaving the others waiting in a
collective, and no process reads a file only process 0 wrote. :func:`gather_strings` lets every process
see what every other one holds (e.g. to check that they all run the same sweep).

On one process (the default) every function here is a plain local call: no collective, no backend
started.
"""

from __future__ import annotations

import io
import json
from collections.abc import Callable, Sequence
from typing import Any

import jax
import numpy as np

from .params import InvalidParameterError

__all__ = ["initialize", "forced_cpu_devices", "split_cpu", "is_process_zero", "share", "on_process_zero",
           "gather_strings"]

#: Bounds of the blocks :func:`share` sends (a power of two in between; a few compiled shapes in all).
_MIN_BLOCK = 1 << 10
_MAX_BLOCK = 1 << 24


def forced_cpu_devices() -> int | None:
    """The CPU device count that XLA_FLAGS forces (``--xla_force_host_platform_device_count=N``), or None."""
    import os
    import re

    forced = re.search(r"--xla_force_host_platform_device_count=(\d+)", os.environ.get("XLA_FLAGS", ""))
    return int(forced.group(1)) if forced else None


def split_cpu(count: int) -> None:
    """Give this process ``count`` CPU devices (``jax_num_cpu_devices``) so that a sweep shards its chunks over
    the cores; call it before any JAX computation. Refused (InvalidParameterError) when ``count`` is not an
    integer >= 1, when XLA_FLAGS already sets ``--xla_force_host_platform_device_count`` to another count, or
    when JAX has already started its backends with another count (e.g. a second call in one process)."""
    if not (isinstance(count, int) and not isinstance(count, bool) and count >= 1):
        raise InvalidParameterError(f"cpu devices = {count!r} must be an integer >= 1")
    forced = forced_cpu_devices()
    if forced is not None and forced != count:
        raise InvalidParameterError(f"cpu devices = {count} but XLA_FLAGS sets "
                                    f"--xla_force_host_platform_device_count={forced}; give one of them")
    try:
        jax.config.update("jax_num_cpu_devices", count)
    except RuntimeError:  # backends already started: fine if they have that many CPU devices
        have = len(jax.devices("cpu"))
        if have != count:
            raise InvalidParameterError(f"cpu devices = {count}: JAX already runs with {have} CPU device(s) in "
                                        "this process (set it before any JAX computation)") from None


def initialize(coordinator: str | None = None, num_processes: int | None = None, process_id: int | None = None,
               *, detect: bool = False, timeout_s: int = 300) -> None:
    """Start ``jax.distributed`` for this process; call it before any JAX computation (``import jaxarray``
    is fine). With ``coordinator`` (``HOST:PORT`` of process 0), ``num_processes`` and ``process_id`` given
    and ``detect`` False, the cluster auto-detection is off and each process keeps all its local devices;
    with ``detect``, what is not given is taken from the cluster environment JAX detects (SLURM, Open MPI,
    ...). ``timeout_s``: how long to wait for the other processes; if they do not all meet by then, JAX
    aborts the process (exit code 134). Raises InvalidParameterError for missing or inconsistent values
    (or no cluster found) and JAX's RuntimeError when a backend has already started."""
    if not detect and None in (coordinator, num_processes, process_id):
        raise InvalidParameterError("give coordinator, num_processes and process_id, or detect=True "
                                    "(a cluster environment such as SLURM)")
    if num_processes is not None and process_id is not None and not 0 <= process_id < num_processes:
        raise InvalidParameterError(f"process_id = {process_id} must be in 0 .. num_processes - 1 = "
                                    f"{num_processes - 1}")
    try:
        jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                                   process_id=process_id, initialization_timeout=timeout_s,
                                   cluster_detection_method=None if detect else "deactivate")
    except ValueError as e:  # jax: a value neither given nor detected
        raise InvalidParameterError(f"jax.distributed: {e} (no cluster environment JAX detects, such as "
                                    "SLURM or Open MPI, supplied it; give it explicitly)") from None


def is_process_zero() -> bool:
    """Whether this process is process 0 (the one that writes); True without ``jax.distributed``."""
    return jax.process_index() == 0


def _broadcast(x: np.ndarray) -> np.ndarray:
    from jax.experimental import multihost_utils

    return np.asarray(multihost_utils.broadcast_one_to_all(x))


def share(arrays: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    """Process 0's ``arrays`` (name -> NumPy array, no objects) on every process; the others pass None.
    Sent as ``.npz`` bytes in blocks of at most 16 MiB, so memory stays bounded by the payload."""
    if jax.process_count() == 1:
        return dict(arrays or {})
    source = is_process_zero()
    if source:
        buf = io.BytesIO()
        np.savez(buf, **(arrays or {}))
        data = buf.getvalue()
    else:
        data = b""
    n = int(_broadcast(np.asarray(len(data), np.int64)))
    block = min(_MAX_BLOCK, max(_MIN_BLOCK, 1 << (n - 1).bit_length()))
    parts = []
    for start in range(0, n, block):
        piece = np.zeros(block, np.uint8)
        if source:
            chunk = np.frombuffer(data[start:start + block], np.uint8)
            piece[: chunk.size] = chunk
        parts.append(_broadcast(piece)[: min(block, n - start)].tobytes())
    if source:
        return dict(arrays or {})
    with np.load(io.BytesIO(b"".join(parts)), allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def on_process_zero(fn: Callable[[], Any], errors: Sequence[type[BaseException]] = ()) -> Any:
    """Run ``fn`` on process 0 only and return its value (JSON-serializable) on every process.

    If ``fn`` raises, process 0 re-raises its error and every other process raises one of the same class
    with the same message when the class is (a subclass of) one of ``errors``, InvalidParameterError,
    OSError or KeyboardInterrupt, else a RuntimeError naming it: every process leaves, none waits."""
    if jax.process_count() == 1:
        return fn()
    known = (*errors, InvalidParameterError, OSError, KeyboardInterrupt)
    if is_process_zero():
        try:
            value = fn()
        except BaseException as e:
            kind = next((i for i, cls in enumerate(known) if isinstance(e, cls)), -1)
            os_args = [e.errno or 0, e.strerror or "", str(e.filename or "")] if isinstance(e, OSError) else []
            share({"error": np.asarray(kind), "type": np.asarray(type(e).__name__),
                   "message": np.asarray(" ".join(str(e).split())), "os": np.asarray(json.dumps(os_args))})
            raise
        share({"value": np.asarray(json.dumps(value))})
        return value
    got = share(None)
    if "value" in got:
        return json.loads(str(got["value"]))
    kind, message = int(got["error"]), str(got["message"])
    if kind < 0:
        raise RuntimeError(f"process 0 failed: {got['type']}: {message}")
    cls = known[kind]
    if issubclass(cls, OSError):
        errno, strerror, filename = json.loads(str(got["os"]))
        raise cls(errno, strerror, filename or None) if strerror else cls(message)
    if issubclass(cls, KeyboardInterrupt):
        raise cls()
    raise cls(message)


def gather_strings(text: str) -> list[str]:
    """Every process's ``text`` (UTF-8), in process order; ``[text]`` on one process."""
    if jax.process_count() == 1:
        return [text]
    from jax.experimental import multihost_utils

    data = text.encode()
    sizes = np.asarray(multihost_utils.process_allgather(np.asarray(len(data), np.int64))).reshape(-1)
    width = 1 << max(6, int(sizes.max() - 1).bit_length())  # a power of two: few compiled shapes
    padded = np.zeros(width, np.uint8)
    padded[: len(data)] = np.frombuffer(data, np.uint8)
    rows = np.asarray(multihost_utils.process_allgather(padded)).reshape(len(sizes), width)
    return [bytes(row[: int(s)]).decode() for row, s in zip(rows, sizes, strict=True)]
