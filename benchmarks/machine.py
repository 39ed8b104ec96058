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
