"""The user guide (docs/user_guide.md) against the code and MODEL.md: no simulation, a few seconds.

- every ``Params``, ``Config`` and ``Design`` field has a row in its table of the guide, with the
  code's default (numerically, relative tolerance 1e-9; per-hinge fields entry by entry);
- every tag is one of seed / standard / assumed / — and equals MODEL.md §2's tag for that field
  (``../shared/reference/MODEL.md`` beside the repository; skipped when that file is absent);
  a field without a MODEL.md §2 row must say — ;
- every ``jaxarray`` subcommand is mentioned, and each command's section names all its options.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

import jaxarray as ja
from jaxarray.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
GUIDE = ROOT / "docs" / "user_guide.md"
MODEL = ROOT.parent / "shared" / "reference" / "MODEL.md"
TAGS = ("seed", "standard", "assumed", "calibrated", "—")
RTOL = 1e-9

#: The MODEL.md §2 row(s) of each field, by a substring of the row's "quantity" cell. Fields not listed here
#: have no §2 row (NO_MODEL_ROW) and the guide must tag them "—".
MODEL_ROWS: dict[str, tuple[str, ...]] = {
    "hub_side": ("hub: square side",),
    "hub_mass": ("hub: square side",),
    "hub_inertia": ("hub: square side",),
    "panel_length": ("panel: length L",),
    "panel_width": ("panel: length L",),
    "panel_thickness": ("panel: length L",),
    "panel_density": ("panel: equivalent density",),
    "panel_modulus": ("panel: equivalent density",),
    "panel_damping": ("panel: structural damping",),
    "journal_radius": ("journal radius R_J",),
    "bearing_radius": ("journal radius R_J",),
    "journal_modulus": ("journal material",),
    "journal_poisson": ("journal material",),
    "bearing_modulus": ("bearing material",),
    "bearing_poisson": ("bearing material",),
    "restitution": ("restitution coefficient",),
    "friction": ("friction coefficient",),
    "friction_v0": ("friction velocity tolerances",),
    "friction_v1": ("friction velocity tolerances",),
    "spring_ratio": ("torsion spring 1", "torsion spring 2"),
    "lock_angle": ("deployment (lock) angles",),
    "ccl_stiffness": ("closed cable loop",),
    "ccl_damping": ("closed cable loop",),
    "latch_stiffness": ("latch stiffness",),
    "latch_damping": ("latch stiffness",),
    "latch_free_play": ("latch free play",),
    "attitude_kp": ("attitude controller gains",),
    "attitude_kd": ("attitude controller gains",),
    "settle_tolerance": ("stabilization tolerance",),
    # Config
    "n_elements": ("elements per panel",),
    "rho_inf": ("spectral radius",),
    # Design
    "stiffness": ("torsion spring 1",),
    "residual_preload": ("residual preload angle",),
}
NO_MODEL_ROW = {
    # Params: the impulse window (MODEL.md §4 asks for it, no §2 row) and the smoothing widths (§3, no values)
    "impulse_window", "contact_width", "normal_epsilon", "friction_width", "latch_width", "impact_velocity_floor",
    "hysteresis_width", "settle_window", "ccl_width",
    # Params: the post-latch forms of MODEL.md §7 (issue 8), no §2 row
    "hook_stiffness_ratio", "hook_damping_ratio", "latch_damping_depth", "latch_overtravel", "latch_dwell",
    "ccl_pulley_radius", "ccl_pretension",
    # Config: model choices and numerical settings
    "system", "joints", "n_panels", "t_end", "dt", "output_interval", "refresh_interval", "newton_iterations",
    "newton_max_iterations",
    "newton_tol", "newton_stop_tol", "newton_stop", "newton_start", "gauss_points", "ccl", "settle_angle",
    "settle_measure",
}
TABLES = {"Params": ("(`jaxarray.Params`)", ja.Params), "Config": ("(`jaxarray.Config`)", ja.Config),
          "Design": ("(`jaxarray.Design`)", ja.Design)}


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table_after(text: str, heading: str) -> list[dict[str, str]]:
    """The rows (header -> cell) of the first Markdown table after the heading line containing ``heading``."""
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith("#") and heading in ln), None)
    assert start is not None, f"no heading containing {heading!r}"
    i = next(i for i in range(start + 1, len(lines)) if lines[i].startswith("|"))
    header = [h.lower() for h in _cells(lines[i])]
    rows = []
    for ln in lines[i + 2:]:
        if not ln.startswith("|"):
            break
        cells = _cells(ln)
        assert len(cells) == len(header), f"malformed row {ln!r}"
        rows.append(dict(zip(header, cells, strict=True)))
    return rows


def _by_field(rows: list[dict[str, str]]) -> dict[str, dict[str, str]]:
    out = {}
    for row in rows:
        name = row["field"].strip("`")
        assert name not in out, f"field {name} has two rows"
        out[name] = row
    return out


def _default(cell: str) -> list[str]:
    """The entries of a default cell: comma-separated, a parenthetical note and backticks removed."""
    return [v.strip().strip("`") for v in re.sub(r"\(.*?\)", "", cell).split(",") if v.strip()]


@pytest.fixture(scope="module")
def guide() -> str:
    return GUIDE.read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def tables(guide) -> dict[str, dict[str, dict[str, str]]]:
    return {kind: _by_field(_table_after(guide, heading)) for kind, (heading, _) in TABLES.items()}


@pytest.mark.parametrize("kind", list(TABLES))
def test_every_field_has_its_default(tables, kind):
    cls = TABLES[kind][1]
    rows = tables[kind]
    names = [f.name for f in dataclasses.fields(cls)]
    assert sorted(rows) == sorted(names), f"{kind} table rows differ from the fields"
    defaults = cls()
    for name in names:
        value = getattr(defaults, name)
        entries = _default(rows[name]["default"])
        if value is None:  # a default resolved from other fields (refresh_interval)
            assert entries == ["None"], f"{kind}.{name}: guide says {entries}, code None"
            continue
        if isinstance(value, str):
            assert entries == [value], f"{kind}.{name}: guide says {entries}, code {value!r}"
            continue
        expected = np.atleast_1d(np.asarray(value, dtype=float))
        try:
            got = np.array([float(v) for v in entries])
        except ValueError:
            pytest.fail(f"{kind}.{name}: default cell {rows[name]['default']!r} is not numeric")
        assert got.shape == expected.shape, f"{kind}.{name}: {got} vs {expected}"
        np.testing.assert_allclose(got, expected, rtol=RTOL, atol=0, err_msg=f"{kind}.{name}")


def test_params_units_match_cli(tables):
    from jaxarray.cli import PARAM_UNITS

    for name, row in tables["Params"].items():
        assert row["unit"] == PARAM_UNITS[name][0], f"{name}: unit {row['unit']!r} vs {PARAM_UNITS[name][0]!r}"


def test_tags_are_known_and_fields_are_classified(tables):
    fields = set()
    for kind, rows in tables.items():
        for name, row in rows.items():
            assert row["tag"] in TAGS, f"{kind}.{name}: tag {row['tag']!r} is not one of {TAGS}"
            if name in NO_MODEL_ROW:
                assert row["tag"] == "—", f"{kind}.{name} has no MODEL.md §2 row, so its tag must be —"
            fields.add(name)
    assert fields == set(MODEL_ROWS) | NO_MODEL_ROW, "classify new fields in MODEL_ROWS or NO_MODEL_ROW"
    assert not set(MODEL_ROWS) & NO_MODEL_ROW


def _model_tags() -> list[tuple[str, str]]:
    """(quantity, tag) of each row of MODEL.md §2's table; the tag is the last tag word of its cell (the
    one that applies to the values, e.g. 'seed names steel; values assumed' -> assumed)."""
    text = MODEL.read_text(encoding="utf-8")
    section = re.search(r"^## 2\..*?(?=^## )", text, flags=re.S | re.M)
    assert section, "MODEL.md has no section 2"
    rows = []
    for line in section.group(0).splitlines():
        if not line.startswith("|") or set(line) <= set("|-: "):
            continue
        quantity, _value, tag = _cells(line)[:3]
        if quantity == "quantity":
            continue
        words = re.findall(r"\b(seed|standard|assumed)\b", tag)
        assert words, f"MODEL.md §2 row {quantity!r} has no tag in {tag!r}"
        rows.append((quantity, words[-1]))
    return rows


def test_tags_match_model(tables):
    if not MODEL.exists():
        pytest.skip(f"{MODEL} not found (MODEL.md lives in the shared reference folder)")
    model = _model_tags()
    for kind, rows in tables.items():
        for name, row in rows.items():
            if name in NO_MODEL_ROW:
                continue
            tags = set()
            for key in MODEL_ROWS[name]:
                hits = [tag for quantity, tag in model if key in quantity]
                assert len(hits) == 1, f"{kind}.{name}: {len(hits)} MODEL.md §2 rows contain {key!r}"
                tags.add(hits[0])
            assert len(tags) == 1, f"{kind}.{name}: its MODEL.md rows disagree ({tags})"
            model_tag = tags.pop()
            # An assumed value calibrated in issue 8 (MODEL.md §7's policy) is tagged "calibrated".
            ok = row["tag"] == model_tag or (row["tag"] == "calibrated" and model_tag == "assumed")
            assert ok, f"{kind}.{name}: guide tag {row['tag']!r} differs from MODEL.md"


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def _section(text: str, command: str) -> str | None:
    m = re.search(rf"^### `jaxarray {re.escape(command)}`.*?(?=^#{{1,3}} |\Z)", text, flags=re.S | re.M)
    return m.group(0) if m else None


def test_every_subcommand_and_option_is_documented(guide):
    commands = _subcommands()
    assert {"simulate", "params", "sweep", "plot", "optimize", "sensitivity", "robust"} <= set(commands)
    for name, sub in commands.items():
        assert f"jaxarray {name}" in guide, f"`jaxarray {name}` is not mentioned in the guide"
        section = _section(guide, name)
        assert section is not None, f"the guide has no section '### `jaxarray {name}`'"
        for action in sub._actions:
            for option in action.option_strings:
                if option.startswith("--") and option != "--help":
                    assert option in section, f"`jaxarray {name} {option}` is not in its section of the guide"
    assert "jaxarray reproduce" in guide


#: Where each Params/Config field's value sits in MODEL.md §2: (row key, position among the numbers of the
#: row's value cell, factor from the printed unit to SI).
MODEL_VALUES: dict[str, tuple[str, int, float]] = {
    "hub_side": ("hub: square side", 0, 1.0), "hub_mass": ("hub: square side", 1, 1.0),
    "hub_inertia": ("hub: square side", 2, 1.0), "panel_length": ("panel: length L", 0, 1.0),
    "panel_width": ("panel: length L", 1, 1.0), "panel_thickness": ("panel: length L", 2, 1.0),
    "panel_density": ("panel: equivalent density", 0, 1.0), "panel_modulus": ("panel: equivalent density", 1, 1.0),
    "panel_damping": ("panel: structural damping", 0, 1.0), "journal_radius": ("journal radius R_J", 0, 1.0),
    "bearing_radius": ("journal radius R_J", 1, 1.0), "journal_modulus": ("journal material", 0, 1e9),
    "journal_poisson": ("journal material", 1, 1.0), "bearing_modulus": ("bearing material", 0, 1e9),
    "bearing_poisson": ("bearing material", 1, 1.0), "restitution": ("restitution coefficient", 0, 1.0),
    "friction": ("friction coefficient", 0, 1.0), "friction_v0": ("friction velocity tolerances", 0, 1.0),
    "friction_v1": ("friction velocity tolerances", 1, 1.0), "ccl_stiffness": ("closed cable loop", 0, 1.0),
    "ccl_damping": ("closed cable loop", 1, 1.0), "latch_stiffness": ("latch stiffness", 0, 1.0),
    "latch_damping": ("latch stiffness", 1, 1.0), "latch_free_play": ("latch free play", 0, 1.0),
    "attitude_kp": ("attitude controller gains", 0, 1.0), "attitude_kd": ("attitude controller gains", 1, 1.0),
    "settle_tolerance": ("stabilization tolerance", 0, 1.0), "n_elements": ("elements per panel", 0, 1.0),
    "rho_inf": ("spectral radius", 0, 1.0),
}
_NUMBER = re.compile(r"(?<![\w.])(\d+(?:\.\d+)?(?:e[-+]?\d+)?)(π)?|(?<![\w.])(π)")


def _model_values() -> dict[str, tuple[list[float], str]]:
    """Row key -> (the numbers of its value cell, multiples of π converted, in order; its tag)."""
    text = MODEL.read_text(encoding="utf-8")
    section = re.search(r"^## 2\..*?(?=^## )", text, flags=re.S | re.M).group(0)
    rows = {}
    for line in section.splitlines():
        if not line.startswith("|") or set(line) <= set("|-: "):
            continue
        quantity, value, tag = _cells(line)[:3]
        if quantity == "quantity":
            continue
        value = re.sub(r"\(.*?\)", "", value)  # drop derived values in parentheses
        nums = []
        for m in _NUMBER.finditer(value):
            if m.group(3):
                nums.append(math.pi)
            else:
                nums.append(float(m.group(1)) * (math.pi if m.group(2) else 1.0))
        rows[quantity] = (nums, re.findall(r"\b(seed|standard|assumed)\b", tag)[-1])
    return rows


def _row(rows: dict, key: str):
    hits = [v for q, v in rows.items() if key in q]
    assert len(hits) == 1, key
    return hits[0]


def test_model_preset_equals_model_md_and_defaults_keep_its_seed_values():
    """The ``model`` preset holds MODEL.md §2's numbers for every field it lists; the package defaults
    (``Params()``, ``Config()``) equal them where MODEL.md tags the value seed or standard (only assumed
    values may be calibrated)."""
    if not MODEL.exists():
        pytest.skip(f"{MODEL} not found (MODEL.md lives in the shared reference folder)")
    from jaxarray.params_file import load_params

    rows = _model_values()
    model = load_params("model")[0]
    defaults = {"Params": ja.Params(), "Config": ja.Config()}
    checked = 0
    for name, (key, pos, unit) in MODEL_VALUES.items():
        nums, tag = _row(rows, key)
        expected = nums[pos] * unit
        kind = "Config" if name in {f.name for f in dataclasses.fields(ja.Config)} else "Params"
        if kind == "Params":
            assert float(getattr(model, name)) == pytest.approx(expected, rel=1e-4), name  # 16.667 is rounded
        if tag in ("seed", "standard"):
            assert float(getattr(defaults[kind], name)) == pytest.approx(expected, rel=1e-4), name
            checked += 1
    lock = _row(rows, "deployment (lock) angles")[0]
    np.testing.assert_allclose(ja.Params().lock_angle, lock, rtol=1e-12)
    np.testing.assert_allclose(model.lock_angle, lock, rtol=1e-12)
    k_range = _row(rows, "torsion spring 1")[0][-2:]
    from jaxarray.design import PRELOAD_RANGE, STIFFNESS_RANGE

    assert STIFFNESS_RANGE == tuple(k_range)
    lo, hi = _row(rows, "residual preload angle")[0][:2]  # "[0.5, 2.5]π"
    np.testing.assert_allclose(PRELOAD_RANGE, (lo * math.pi, hi * math.pi), rtol=1e-12)
    assert checked >= 4  # n_elements, journal and bearing radius, settle_tolerance (seed); lock angles above
