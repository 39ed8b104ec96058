"""Sweep figures (jaxarray.plots) on a synthetic SweepResult: no simulation, seconds to run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from jaxarray import Config, Params
from jaxarray.indices import INDEX_NAMES
from jaxarray.plots import sweep as plots
from jaxarray.results import SweepResult

PNG = b"\x89PNG\r\n\x1a\n"
K = np.array([0.05, 0.12, 0.25])  # [N m/rad]
THETA_PI = np.array([0.5, 1.0, 1.5, 2.0])  # [pi rad]
FAILED, NOT_LATCHED, NOT_SETTLED = 5, 7, 2  # design numbers (K-major: i * 4 + j)


def _sweep(system: str = "flexible", shape: tuple[int, int] = (3, 4), series: bool = True,
           scale: float = 1.0) -> SweepResult:
    nk, nt = shape
    k = K if nk == 3 else np.linspace(0.1, 0.5, nk)
    th = THETA_PI if nt == 4 else np.linspace(0.5, 2.5, nt)
    kk, tt = np.meshgrid(k, th * math.pi, indexing="ij")
    kk, tt = kk.ravel(), tt.ravel()
    n = kk.size
    rng = np.random.default_rng(0)
    indices = {name: scale * (1.0 + kk * 10 + tt + rng.uniform(0, 0.1, n)) for name in INDEX_NAMES}
    status = np.zeros(n, int)
    if shape == (3, 4):
        status[FAILED] = 1 | 2 | 4
        status[NOT_LATCHED] = 2 | 4
        status[NOT_SETTLED] = 4
        for name in INDEX_NAMES:
            indices[name][FAILED] = np.nan
            indices[name][NOT_LATCHED] = np.nan
        indices["stabilization_time"][NOT_SETTLED] = np.nan
    ser = None
    if series:
        m = 20
        t = np.linspace(0.0, 2.0, m)
        ser = {"t": t,
               "theta": np.zeros((n, m, 2)), "psi": np.zeros((n, m, 2)),
               "contact_force_peak": rng.uniform(0, 5, (n, m, 2)),
               "impulse": rng.uniform(0, 1, (n, m, 2)),
               "lock_torque": rng.normal(0, 1, (n, m, 2)),
               "ccl_torque": rng.normal(0, 0.1, (n, m, 1)),
               "energy": rng.uniform(0, 1, (n, m))}
    return SweepResult(
        designs={"stiffness": kk, "residual_preload": tt}, varied={}, indices=indices, status=status,
        failure_time=np.where(status & 1, 0.7, np.nan), hinge_latch_time=np.full((n, 2), 1.0),
        newton_iterations=np.full(n, 3), newton_correction=np.zeros(n), params=Params(),
        config=Config(system=system), series=ser, grid_shape=shape)


def _is_png(path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG


def _colourbar_labels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"]


def test_response_surfaces_write_files(tmp_path):
    out = tmp_path / "new" / "figs"
    paths = plots.plot_response_surfaces(_sweep(), out)
    names = sorted(p.name for p in paths)
    assert names == sorted([f"surface_{n}.png" for n in INDEX_NAMES] + ["surfaces.png"])
    assert all(_is_png(p) for p in paths)


def test_surface_labels_and_nan_marks():
    r = _sweep()
    fig = plots.figure_surface(r, "latch_time")
    ax = fig.axes[0]
    assert _colourbar_labels(fig) == ["latch time [s]"]
    assert "π" in ax.get_ylabel() and "θ_r" in ax.get_ylabel()
    assert "[N·m/rad]" in ax.get_xlabel()
    assert "flexible" in ax.get_title() and "clearance" in ax.get_title()
    marks = {line.get_label(): line for line in ax.get_lines() if line.get_label().startswith("no value")}
    assert set(marks) == {"no value: run failed (1)", "no value: not latched (1)"}
    failed = marks["no value: run failed (1)"]
    assert failed.get_marker() == "x"
    assert failed.get_xdata()[0] == pytest.approx(K[1])
    assert failed.get_ydata()[0] == pytest.approx(THETA_PI[1])
    legend_texts = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert "no value: run failed (1)" in legend_texts
    # values are annotated on a small grid: one text per finite cell (10 of 12)
    assert len(ax.texts) == 10


def test_surface_units_and_not_settled_reason():
    r = _sweep()
    assert _colourbar_labels(plots.figure_surface(r, "max_lock_torque")) == ["max lock torque [N·m]"]
    assert _colourbar_labels(plots.figure_surface(r, "impulse_sum")) == ["impulse sum [N·s]"]
    ax = plots.figure_surface(r, "stabilization_time").axes[0]
    labels = {line.get_label() for line in ax.get_lines()}
    assert "no value: not settled (1)" in labels


def test_overview_has_five_panels():
    fig = plots._figure_surfaces(_sweep(system="rigid"))
    assert len(_colourbar_labels(fig)) == 5
    assert "rigid" in fig.get_suptitle()


def test_large_grid_uses_contours(tmp_path):
    from matplotlib.contour import ContourSet

    r = _sweep(shape=(10, 12))
    fig = plots.figure_surface(r, "max_contact_force")
    assert any(isinstance(c, ContourSet) for c in fig.axes[0].get_children())
    paths = plots.plot_response_surfaces(r, tmp_path, formats=("png", "svg"))
    assert len(paths) == 12 and all(p.stat().st_size > 0 for p in paths)


def test_surfaces_need_grid(tmp_path):
    r = dataclasses.replace(_sweep(), grid_shape=None)
    with pytest.raises(ValueError, match="grid_shape"):
        plots.plot_response_surfaces(r, tmp_path)
    assert not list(tmp_path.iterdir())


def test_nearest_stiffness():
    r = _sweep()
    assert plots.nearest_stiffness(r, 0.1) == pytest.approx(0.12)
    assert plots.nearest_stiffness(r, 0.2) == pytest.approx(0.25)
    assert plots.nearest_stiffness(r, 10.0) == pytest.approx(0.25)


def test_series_by_preload_files(tmp_path):
    paths = plots.plot_series_by_preload(_sweep(), tmp_path, stiffness=(0.1, 0.2, 0.11))
    assert [p.name for p in paths] == ["series_K0.12.png", "series_K0.25.png"]  # 0.11 -> 0.12 again: once
    assert all(_is_png(p) for p in paths)


def test_series_figure_content():
    r = _sweep()
    fig = plots._figure_series(r, 0.12)
    ax_f, ax_lk, ax_c = fig.axes[:3]
    assert ax_f.get_ylabel().endswith("[N]") and ax_lk.get_ylabel().endswith("[N·m]")
    assert ax_c.get_ylabel().endswith("[N·m]") and ax_c.get_xlabel() == "time t [s]"
    assert len(ax_f.get_lines()) == 4 * 2 and len(ax_lk.get_lines()) == 4 * 2 and len(ax_c.get_lines()) == 4
    # first line: K index 1, first preload -> design 4, joint 1
    np.testing.assert_allclose(ax_f.get_lines()[0].get_ydata(), r.series["contact_force_peak"][4, :, 0])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["θ_r = 0.5π", "θ_r = 1π (run failed; not latched)", "θ_r = 1.5π", "θ_r = 2π (not latched)"]
    assert "K = 0.12 N·m/rad" in fig.get_suptitle()


def test_series_of_one_panel_has_no_cable_loop_axis():
    """One panel, one joint, one hinge, no cable loop (ccl_torque (designs, samples, 0)): two axes, time on the last."""
    r = _sweep()
    one = {k: (v[..., :1] if v.ndim == 3 else v) for k, v in r.series.items()}
    one["ccl_torque"] = r.series["ccl_torque"][..., :0]
    r = dataclasses.replace(r, series=one, config=Config(n_panels=1))
    fig = plots._figure_series(r, 0.12)
    axes = [ax for ax in fig.axes if ax.get_lines()]
    assert len(fig.axes) == 2 and axes == fig.axes
    assert fig.axes[-1].get_xlabel() == "time t [s]" and "CCL" not in " ".join(ax.get_ylabel() for ax in fig.axes)


def test_series_need_series(tmp_path):
    with pytest.raises(ValueError, match="series"):
        plots.plot_series_by_preload(_sweep(series=False), tmp_path)


def test_system_comparison(tmp_path):
    r1, r2 = _sweep("flexible"), _sweep("rigid", scale=0.5)
    paths = plots.plot_system_comparison({"flexible": r1, "rigid": r2}, tmp_path / "cmp")
    assert sorted(p.name for p in paths) == sorted(f"compare_{n}.png" for n in INDEX_NAMES)
    assert all(_is_png(p) for p in paths)

    ax = plots._figure_compare({"flexible": r1, "rigid": r2}, "latch_time").axes[0]
    lines = ax.get_lines()
    assert len(lines) == 2 * 3
    assert [line.get_linestyle() for line in lines] == ["-"] * 3 + ["--"] * 3
    np.testing.assert_allclose(lines[3].get_ydata(), r2.grid("latch_time")[0])
    np.testing.assert_allclose(lines[0].get_xdata(), THETA_PI)
    assert ax.get_ylabel() == "latch time [s]" and "π" in ax.get_xlabel()


def test_system_comparison_needs_same_grid(tmp_path):
    with pytest.raises(ValueError, match="different"):
        plots.plot_system_comparison({"a": _sweep(), "b": _sweep(shape=(10, 12))}, tmp_path)
    with pytest.raises(ValueError, match="grid_shape"):
        plots.plot_system_comparison({"a": dataclasses.replace(_sweep(), grid_shape=None)}, tmp_path)
