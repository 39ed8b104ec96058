"""The machine a benchmark ran on, for its results file (shared by the scripts in ``benchmarks/``)."""

from __future__ import annotations

import os
import platform
from typing import Any


def machine_info(**extra: Any) -> dict[str, Any]:
    """CPU model and count, usable CPUs, load average, platform, Python/JAX versions, backend, devices and
    XLA_FLAGS, plus ``extra``. Importing JAX here starts its backend: call it where the benchmark would."""
    import jax
    import jaxlib

    model = ""
    try:
        with open("/proc/cpuinfo") as fh:
            model = next((ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")), "")
    except OSError:
        pass
    return dict(cpu_count=os.cpu_count(), cpus_usable=len(os.sched_getaffinity(0)), cpu_model=model,
                load_average_at_start=list(os.getloadavg()), platform=platform.platform(),
                python=platform.python_version(), jax=jax.__version__, jaxlib=jaxlib.__version__,
                backend=jax.default_backend(), devices=[str(d) for d in jax.devices()],
                xla_flags=os.environ.get("XLA_FLAGS", "")) | extra


def cpu_jiffies() -> tuple[int, int] | None:
    """(stolen, total) CPU jiffies since boot from /proc/stat's ``cpu`` line (Linux; None elsewhere). On a
    virtual machine the stolen share of an interval (:func:`stolen_share`) says how much of it the host gave
    to other guests: timings from intervals with much stolen time are not comparable."""
    try:
        with open("/proc/stat") as fh:
            fields = [int(x) for x in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def stolen_share(start: tuple[int, int] | None) -> float | None:
    """The share of CPU time stolen by the host since ``start`` (a :func:`cpu_jiffies` reading)."""
    end = cpu_jiffies()
    if start is None or end is None or end[1] <= start[1]:
        return None
    return (end[0] - start[0]) / (end[1] - start[1])
