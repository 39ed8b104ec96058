"""Which of the seed's qualitative findings (MODEL.md §6, items 1-7) hold in our model?

Runs (or reuses, resumably) the seed's 5 x 5 sweep of both systems, checks each finding with a
stated numerical criterion, and writes ``OUT/findings.md`` + ``OUT/findings.json`` with the numbers
and the figures (response surfaces, both-system comparisons, series). For every finding that does
not hold, a small sweep over the assumed values it may hinge on (MODEL.md §2 tags them
*assumed*: cable loop, latch, friction, restitution) on the 3 x 3 sub-grid K in {0.1, 0.3, 0.5},
theta_r in {0.5, 1.5, 2.5} pi reports the values for which it appears.

    python experiments/findings.py --out experiments/output/findings            # full study
    python experiments/findings.py --out /tmp/f --t-end 3 --grid 3x3 --no-probe   # quick look
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import jaxarray as ja
from jaxarray.design import design_grid
from jaxarray.findings import check
from jaxarray.plots import plot_response_surfaces, plot_series_by_preload, plot_system_comparison
from jaxarray.results import PER_DESIGN_NAMES, SweepResult, jsonable
from jaxarray.sweeps import sweep

SYSTEMS = ("flexible", "rigid")
#: Assumed values (MODEL.md §2) each finding may hinge on, probed at FACTORS times the default or
#: at the ABSOLUTE values; and the systems each finding needs.
PROBES = {
    1: ("ccl_stiffness", "friction"),
    2: ("latch_damping",),
    3: ("ccl_stiffness", "ccl_damping"),
    4: ("latch_stiffness", "latch_damping"),
    5: ("ccl_stiffness", "friction"),
    6: ("latch_damping", "panel_damping"),
    7: ("panel_damping", "latch_damping"),
}
NEEDS = {1: SYSTEMS, 2: ("rigid",), 3: ("rigid",), 4: SYSTEMS, 5: SYSTEMS, 6: SYSTEMS, 7: SYSTEMS}
#: Parameters of the flexible panels only: the rigid system's probe is its default sub-grid.
FLEXIBLE_ONLY = ("panel_damping", "panel_modulus")
FACTORS = (0.2, 5.0)
ABSOLUTE = {"restitution": (0.5, 1.0), "latch_free_play": (0.005, 0.02), "friction": (0.0, 0.3),
            "panel_damping": (1e-4, 1e-5)}


def run_sweeps(out: Path, params: ja.Params, grid: tuple[int, int], t_end: float, series: bool,
               tag: str, systems=SYSTEMS) -> dict[str, SweepResult]:
    designs = design_grid(shape=grid)
    res = {}
    for system in systems:
        config = ja.Config(system=system, t_end=t_end)
        res[system] = sweep(params, designs, config, out=out / f"{tag}_{system}", resume=True, series=series,
                            grid_shape=grid)
    return res


def probe_values(name: str) -> list[float]:
    if name in ABSOLUTE:
        return list(ABSOLUTE[name])
    default = float(np.asarray(getattr(ja.Params(), name)))
    return [default * f for f in FACTORS]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="experiments/output/findings", help="output folder")
    ap.add_argument("--grid", default="5x5", help="main grid N_KxN_THETA (default 5x5)")
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated time [s] (default 8)")
    ap.add_argument("--no-probe", action="store_true", help="skip the assumed-value sweeps")
    args = ap.parse_args(argv)
    out = Path(args.out)
    grid = tuple(int(x) for x in args.grid.lower().split("x"))
    params = ja.Params()

    main_res = run_sweeps(out, params, grid, args.t_end, True, "main")
    figures = out / "figures"
    for system, r in main_res.items():
        plot_response_surfaces(r, figures / system)
        plot_series_by_preload(r, figures / system)
    plot_system_comparison(main_res, figures / "compare")

    report = {"grid": list(grid), "t_end": args.t_end, "findings": [], "probes": []}
    for k in range(1, 8):
        report["findings"].append(check(k, main_res))

    if not args.no_probe:
        sub = (3, 3)
        base = {s: _subgrid(r, grid, sub) for s, r in main_res.items()} if grid == (5, 5) else None
        for item in report["findings"]:
            if item["holds"]:
                continue
            k = item["finding"]
            for name in PROBES[k]:
                rows = []
                if base is not None:
                    rows.append({"value": float(np.asarray(getattr(params, name))), "default": True,
                                 **_summary(check(k, base))})
                systems = [s for s in NEEDS[k] if base is None or not (s == "rigid" and name in FLEXIBLE_ONLY)]
                for value in probe_values(name):
                    res = run_sweeps(out / "probes", params.replace(**{name: value}), sub, args.t_end,
                                     k == 3, f"{name}={value:g}", systems)
                    if base is not None:
                        res = {s: res.get(s, base[s]) for s in NEEDS[k]}
                    rows.append({"value": value, "default": False, **_summary(check(k, res))})
                report["probes"].append({"finding": k, "parameter": name, "rows": rows})

    (out / "findings.json").write_text(json.dumps(jsonable(report), indent=1))
    (out / "findings.md").write_text(render(report))
    print((out / "findings.md").read_text())
    return 0


def _summary(c: dict) -> dict:
    return {"holds": c["holds"], "numbers": c["numbers"]}


def _subgrid(r: SweepResult, grid, sub) -> SweepResult:
    """The 3 x 3 sub-grid (every other K and theta_r) of a 5 x 5 sweep."""
    idx = np.arange(len(r)).reshape(grid)[::2, ::2].ravel()
    pick = lambda d: {k: v[idx] for k, v in d.items()}  # noqa: E731
    series = None
    if r.series is not None:
        series = {"t": r.series["t"]} | {k: v[idx] for k, v in r.series.items() if k != "t"}
    return SweepResult(designs=pick(r.designs), varied=pick(r.varied), indices=pick(r.indices),
                       **{name: getattr(r, name)[idx] for name in PER_DESIGN_NAMES},
                       params=r.params, config=r.config, series=series, grid_shape=sub)


def _fmt_numbers(nums) -> str:
    return json.dumps(jsonable(nums), separators=(", ", ": ")).replace('"', "")


def render(report: dict) -> str:
    g = report["grid"]
    lines = [f"# The seed's findings (MODEL.md §6) in our model — {g[0]} x {g[1]} sweep, t_end = "
             f"{report['t_end']:g} s", "",
             "| # | finding | holds? | criterion | numbers |", "|---|---|---|---|---|"]
    for item in report["findings"]:
        lines.append(f"| {item['finding']} | {item['text']} | {'yes' if item['holds'] else '**no**'} | "
                     f"{item['criterion']} | {_fmt_numbers(item['numbers'])} |")
    if report["probes"]:
        lines += ["", "## Findings that do not hold, against the assumed values they may hinge on", "",
                  "3 x 3 sub-grid (K in {0.1, 0.3, 0.5} N m/rad, theta_r in {0.5, 1.5, 2.5} pi), one parameter "
                  "changed at a time; the default row is the main sweep's sub-grid.", ""]
        for p in report["probes"]:
            lines += [f"### Finding {p['finding']} vs {p['parameter']}", "", "| value | holds? | numbers |",
                      "|---|---|---|"]
            for row in p["rows"]:
                tag = " (default)" if row["default"] else ""
                lines.append(f"| {row['value']:g}{tag} | {'yes' if row['holds'] else 'no'} | "
                             f"{_fmt_numbers(row['numbers'])} |")
            lines.append("")
    lines += ["", "Figures: `figures/<system>/surface_*.png` (response surfaces), `figures/compare/compare_*.png` "
              "(both systems), `figures/<system>/series_K*.png` (contact force, lock and CCL torque)."]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
