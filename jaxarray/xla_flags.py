"""XLA's CPU options for the stepping loops, set in ``XLA_FLAGS`` when jaxarray is imported.

XLA's CPU runtime runs a program as a sequence of kernels ("thunks"), each with its own dispatch cost; a time
step of this model is a few hundred small kernels on arrays of a few dozen entries, so at small batches the
dispatch, not the arithmetic, sets the step time (XLA's defaults: one rigid clearance design 19.3 us per step,
a batch of eight 38.6 us).
XLA can compile a whole while loop into one kernel instead (its ``SmallWhileLoopHoistingPass``, JAX issue
#26145), but only a loop whose body reads and writes fewer bytes than ``xla_cpu_small_while_loop_byte_threshold``
and that holds no custom kernel: the YNNPACK fusions of small dot products are custom kernels.
:data:`CPU_OPTIONS` raises the threshold to 1 GiB and turns the YNNPACK fusions off, so the step and output loops
become one kernel each (the refresh loop, which calls LAPACK, stays a loop of kernels). Measured
(``benchmarks/xla_flags_ab.py`` -> ``benchmarks/results/xla_flags_ab.json``; README, Performance): single
designs 2.3-6.2x faster, batches of 25 up to 1.6x.

:func:`apply` adds to ``XLA_FLAGS`` what the user has not set there already (an option the user names is kept
as given); ``JAXARRAY_XLA_FLAGS=0`` leaves ``XLA_FLAGS`` alone. XLA reads its flags once, when JAX starts its
first backend, so importing jaxarray after a JAX computation has run changes nothing in that process and warns.
XLA aborts the process on a flag it does not know, and the YNNPACK option is experimental, so the options are
set only for the jaxlib releases they were checked on (:data:`CHECKED_JAXLIB`); with another jaxlib XLA keeps its
defaults until that release is checked (``benchmarks/xla_flags_ab.py``, ``tests/test_xla_flags.py``).
"""

from __future__ import annotations

import os
import warnings
from importlib import metadata

__all__ = ["CHECKED_JAXLIB", "CPU_OPTIONS", "SMALL_LOOP_BYTES", "apply", "checked_jaxlib", "with_cpu_options"]

#: jaxlib (major, minor) releases whose XLA knows both options and was measured with them.
CHECKED_JAXLIB = ((0, 10),)

#: Largest bytes a while loop's body may access for XLA's CPU compiler to emit the loop as one kernel.
SMALL_LOOP_BYTES = 1 << 30
#: ``(flag, value)`` pairs :func:`apply` sets; ``xla_backend_extra_options`` is a comma-separated ``key=value``
#: list, of which only the threshold's key is set.
CPU_OPTIONS = (("xla_cpu_experimental_ynn_fusion_type", ""),
               ("xla_backend_extra_options", f"xla_cpu_small_while_loop_byte_threshold={SMALL_LOOP_BYTES}"))


def with_cpu_options(flags: str) -> str:
    """``flags`` with :data:`CPU_OPTIONS` added where it does not name them (an extra option's key counts)."""
    tokens = flags.split()
    for flag, value in CPU_OPTIONS:
        prefix = f"--{flag}="
        named = [k for k, tok in enumerate(tokens) if tok.startswith(prefix)]
        if flag == "xla_backend_extra_options" and named:
            k = named[-1]
            key = value.split("=")[0]
            entries = [e for e in tokens[k][len(prefix):].split(",") if e]
            if not any(e.split("=")[0] == key for e in entries):
                tokens[k] = prefix + ",".join([*entries, value])
        elif not named:
            tokens.append(prefix + value)
    return " ".join(tokens)


def checked_jaxlib(version: str) -> bool:
    """Whether jaxlib ``version`` (e.g. ``"0.10.2"``) is one of :data:`CHECKED_JAXLIB`."""
    try:
        major, minor = (int(part) for part in version.split(".")[:2])
    except ValueError:
        return False
    return (major, minor) in CHECKED_JAXLIB


def apply() -> bool:
    """Add :data:`CPU_OPTIONS` to ``XLA_FLAGS`` (unless ``JAXARRAY_XLA_FLAGS=0`` or the installed jaxlib is not one of
    :data:`CHECKED_JAXLIB`); True if ``XLA_FLAGS`` changed. Warns (RuntimeWarning) when it changed but a JAX backend
    has already started, which will not read it."""
    if os.environ.get("JAXARRAY_XLA_FLAGS", "1") == "0":
        return False
    try:
        if not checked_jaxlib(metadata.version("jaxlib")):
            return False
    except metadata.PackageNotFoundError:
        return False
    before = os.environ.get("XLA_FLAGS", "")
    after = with_cpu_options(before)
    if after == before:
        return False
    os.environ["XLA_FLAGS"] = after
    try:  # JAX's own (private) record of started backends; without it, no warning
        from jax._src.xla_bridge import backends_are_initialized
    except ImportError:
        return True
    if backends_are_initialized():
        warnings.warn("jaxarray sets XLA_FLAGS for faster stepping loops on CPU, but a JAX backend has already "
                      "started in this process and XLA reads its flags only once: import jaxarray before the first "
                      "JAX computation (or set XLA_FLAGS yourself; see jaxarray.xla_flags)", RuntimeWarning,
                      stacklevel=3)
    return True
