"""jaxarray's XLA CPU options (jaxarray.xla_flags): merged into XLA_FLAGS without overriding the user's, and in
effect: the simulate program's output and step loops compile to single kernels (XLA's small-call regions)."""

import importlib.metadata
import math
import os
import re

import jax
import pytest

import jaxarray as ja
from jaxarray import xla_flags
from jaxarray.simulate import simulate_unchecked

THRESHOLD = f"xla_cpu_small_while_loop_byte_threshold={xla_flags.SMALL_LOOP_BYTES}"


def test_options_are_added_where_the_flags_do_not_name_them():
    assert xla_flags.with_cpu_options("").split() == ["--xla_cpu_experimental_ynn_fusion_type=",
                                                      f"--xla_backend_extra_options={THRESHOLD}"]
    mixed = "--xla_force_host_platform_device_count=2 --xla_backend_extra_options=foo=1"
    assert xla_flags.with_cpu_options(mixed).split() == [
        "--xla_force_host_platform_device_count=2", f"--xla_backend_extra_options=foo=1,{THRESHOLD}",
        "--xla_cpu_experimental_ynn_fusion_type="]


def test_the_users_own_values_are_kept():
    mine = ("--xla_cpu_experimental_ynn_fusion_type=dot "
            "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=0")
    assert xla_flags.with_cpu_options(mine) == mine
    once = xla_flags.with_cpu_options("--xla_cpu_use_fusion_emitters=false")
    assert xla_flags.with_cpu_options(once) == once  # idempotent


def test_only_checked_jaxlib_releases_get_the_options():
    """XLA aborts on a flag it does not know: other releases keep XLA's defaults."""
    assert xla_flags.checked_jaxlib("0.10.2") and xla_flags.checked_jaxlib("0.10.0.dev20261201")
    assert not any(xla_flags.checked_jaxlib(v) for v in ("0.11.0", "0.9.9", "1.0", "unknown"))


#: The tests below need the options in effect: on a jaxlib not yet checked (a newer release) they are skipped, and
#: that release needs benchmarks/xla_flags_ab.py and an entry in CHECKED_JAXLIB.
CHECKED = pytest.mark.skipif(not xla_flags.checked_jaxlib(importlib.metadata.version("jaxlib")),
                             reason="jaxlib is not one of jaxarray.xla_flags.CHECKED_JAXLIB: the options are not set")


@CHECKED
def test_apply_sets_nothing_when_opted_out_or_already_set_and_warns_after_the_backend_started(monkeypatch):
    jax.devices()  # the backend starts with this process's flags (XLA reads them then, once), not the ones below
    assert xla_flags.apply() is False  # this process: set on import (tests/conftest.py imports jaxarray)
    assert THRESHOLD in os.environ["XLA_FLAGS"]
    monkeypatch.setenv("XLA_FLAGS", "")
    monkeypatch.setenv("JAXARRAY_XLA_FLAGS", "0")
    assert xla_flags.apply() is False and os.environ["XLA_FLAGS"] == ""
    monkeypatch.delenv("JAXARRAY_XLA_FLAGS")
    with pytest.warns(RuntimeWarning, match="reads its flags only once"):
        assert xla_flags.apply() is True
    assert THRESHOLD in os.environ["XLA_FLAGS"]


@CHECKED
def test_the_stepping_loops_compile_to_single_kernels():
    """With the options in effect the loops inside the refresh loop (outputs, steps, Newton) are small-call regions;
    under XLA's defaults only the pivoting loops of the LAPACK inverse are (4 for this program: measured)."""
    config = ja.Config(system="rigid", t_end=0.002, dt=1e-4, output_interval=1e-3)
    fn = jax.jit(lambda k: simulate_unchecked(ja.Params(), ja.Design(k, math.pi), config))
    text = fn.lower(0.2).compile().as_text()
    regions = re.findall(r'xla_cpu_small_call="true"[^\n]*op_name="([^"]*)"', text)
    assert any("jit(inv)" not in name for name in regions), regions
