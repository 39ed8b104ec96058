"""Static configuration: everything that fixes array shapes or the compiled program.

A change here recompiles; values that vmap live in :class:`jaxarray.Params`.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import warnings
from typing import Literal

import numpy as np

from .params import InvalidParameterError, Params

__all__ = ["Config", "DEFAULT_DT", "DEFAULT_NEWTON_MAX_ITERATIONS", "DEFAULT_REFRESH_INTERVAL", "MAX_STEPS",
           "IDEAL_JOINT_RHO_INF_MAX", "CONTACT_RHO_INF_MAX", "warn_undamped_contact"]


#: Relative mismatch below which a time is taken as a whole multiple of another (round-off of decimals).
_MULTIPLE_RTOL = 1e-9
#: Default time step per (system, joints) [s], from the time-step studies in ``benchmarks/results/timestep_*.json``
#: (``benchmarks/timestep_convergence.py``) and a run of the whole 5 x 5 design box at that step. Clearance joints need
#: the contact step: at 4e-5 s two of the three flexible check designs fail. Ideal joints have no contact: from 1e-4 s
#: latch time, stabilization time and impulse sum move by at most 0.005 %, 0.003 % and 0.1 % down to 2.5e-5 s on both
#: systems, and the rigid F_max by 1 %; but at 1e-4 s the flexible design (K, theta_r) = (0.4, 2 pi) fails at t = 1.39 s
#: as hinge 1 meets its hook's corner (so does Exudyn at that step,
#: ``benchmarks/results/exudyn_side_by_side_intel.json``; on another machine (0.4, 2.5 pi) fails too,
#: ``exudyn_side_by_side.json``: which of them fail flips with round-off), so flexible ideal-joint runs take 5e-5 s,
#: where every box design runs. (Those failures hit the Newton cap of 20 of the time: at the cap of 50 that
#: flexible ideal joints take now the box runs through at 1e-4 s too, ``exudyn_side_by_side_refresh_2ms.json``; but on
#: a 9 x 9 grid over the box one design of 81 still diverges at 1e-4 s and none at 5e-5 s,
#: ``timestep_flexible_ideal_9x9/``, so the step stays.) The flexible F_max of the fastest design is a latch-engagement
#: spike that no step studied converges (295 / 343 / 313 / 236 N at 2e-4 / 1e-4 / 5e-5 / 2.5e-5 s).
DEFAULT_DT = {("flexible", "clearance"): 2.0e-5, ("rigid", "clearance"): 2.0e-5,
              ("flexible", "ideal"): 5.0e-5, ("rigid", "ideal"): 1.0e-4}
#: Longest default interval between refreshes of the Newton iteration matrix [s], per (system, joints)
#: (``benchmarks/refresh_interval.py`` -> ``benchmarks/results/refresh_interval.json``: 25 designs, 1.3 s, each model
#: against a converged reference). The refresh (the bodies' tangent stiffness and damping by forward mode, the slow
#: interface blocks, the inverse of J_s) cost ~73 us per design with clearance joints and ~155 us with ideal ones when
#: J_s was inverted whole (flexible, batch 25, 2 cores; ``benchmarks/results/refresh_cost_*.json``; with ideal joints it
#: is now inverted through the Schur complement of the constraints, 17 % less in a busy minute), a large share of a
#: step when it ran at every 1 ms output (every 20 steps with flexible ideal joints). The contact, hinge and latch terms
#: are exact at every Newton iteration (Woodbury) whatever the interval, so only the panels' stiffness and damping go
#: stale. At 2 ms the runs stay within 1.6e-6 rad (theta) and 1.5e-3 (F_max, relative) of the reference with clearance
#: joints, 2.7e-6 rad and 4.1e-4 with ideal ones: 2-3.5 times the distance of a refresh at every output (the Newton
#: rule's own error), far inside the time-step error (F_max 9 % and 25 % on halving dt). At 4 ms one flexible
#: ideal-joint design moves by 1.4e-4 rad and 2 % in F_max (100 times), so 4 ms is not the default; pass it for
#: exploratory sweeps. The clearance-joint 5 x 5 boxes run through at 2 ms (8 s, flexible and rigid;
#: ``benchmarks/results/sweep_5x5_*_refresh_2ms/``), and so does the flexible ideal-joint one with the Newton cap of
#: :data:`DEFAULT_NEWTON_MAX_ITERATIONS` (``benchmarks/ideal_refresh_box.py`` ->
#: ``benchmarks/results/ideal_refresh_box.json``: within 1.35e-6 rad of a refresh at every output, latch and
#: stabilization times identical, 21 % faster per design-step). Rigid panels on ideal joints keep the refresh at every
#: output: their refresh is cheap and their box was not rerun at 2 ms.
DEFAULT_REFRESH_INTERVAL = {("flexible", "clearance"): 2.0e-3, ("rigid", "clearance"): 2.0e-3,
                            ("flexible", "ideal"): 2.0e-3, ("rigid", "ideal"): 1.0e-3}
#: Default most Newton iterations of one step, per (system, joints). Flexible panels on ideal joints refreshed every
#: 2 ms: at (K, theta_r) = (0.4, 2.5 pi), t = 1.35 s, one step needs more than 20 (the matrix's panel stiffness is up to
#: 2 ms old as hinge 2 hooks) and converges within 50 (``ideal_refresh_box.json``); 20 elsewhere (latch free play on
#: the flexible system needs up to ~15 at a few steps). Only a step that has not converged takes more than one, so the
#: cap costs only where a run would otherwise have failed.
DEFAULT_NEWTON_MAX_ITERATIONS = {("flexible", "clearance"): 20, ("rigid", "clearance"): 20,
                                 ("flexible", "ideal"): 50, ("rigid", "ideal"): 20}
#: Fields whose None is the model's default, with their tables per (system, joints), resolved on construction.
_MODEL_DEFAULTS = {"dt": DEFAULT_DT, "newton_max_iterations": DEFAULT_NEWTON_MAX_ITERATIONS}
#: Config fields that must be integers, with their smallest values, and those that must be real numbers (``dt``,
#: ``newton_max_iterations`` and ``refresh_interval`` may be None: their defaults).
_INTEGER_MINIMUM = {"n_panels": 1, "n_elements": 1, "newton_iterations": 1, "newton_max_iterations": 1,
                    "gauss_points": 2}
_REAL_FIELDS = ("t_end", "dt", "output_interval", "refresh_interval", "rho_inf", "newton_tol", "newton_stop_tol")
#: Most time steps one run may take (1e9 steps of 2e-5 s is 5.5 hours of simulated time).
MAX_STEPS = 10**9


def _check_multiple(name: str, value: float, unit_name: str, unit: float) -> None:
    """Refuse ``value`` unless it is a whole number of ``unit`` (so outputs fall where their times say)."""
    q = value / unit
    n = round(q)
    if n >= 1 and abs(q - n) <= _MULTIPLE_RTOL * q:
        return
    lo, hi = max(1, math.floor(q)), math.ceil(q)
    if unit_name == "dt":
        near = sorted({value / hi, value / lo})
        fix = f"dt = {' or '.join(f'{v:.6g}' for v in near)}"
    else:
        near = sorted({lo * unit, hi * unit})
        fix = f"{name} = {' or '.join(f'{v:.6g}' for v in near)}"
    raise InvalidParameterError(f"{name} = {value!r} is not a whole number of {unit_name} = {unit!r} "
                                f"({q:.6g}); nearest valid: {fix}")


#: Largest rho_inf for which ideal-joint reactions are trusted: the algorithmic Lagrange multipliers of the
#: index-3 constraints lose their numerical damping as rho_inf -> 1 (the convergence analysis of generalized-alpha
#: for constrained systems, Arnold & Bruls 2007, assumes rho_inf < 1) and grow from round-off. Measured
#: (benchmarks/rho_inf_reactions.py, default design, 4 s): F_max within 0.03 % of rho_inf = 0.8's at 0.9 and 0.95;
#: a spurious 1.4 kN spike at 0.99 (rigid, dt 2.5e-5 s); at 1 the reaction grows to 31 kN (rigid, 1e-4 s), 9 MN
#: (rigid, 2.5e-5 s) and 1.8 kN (flexible, 1e-5 s; F_max 86.8 N below), the latch times unchanged. Config warns
#: above it.
IDEAL_JOINT_RHO_INF_MAX = 0.95
#: Largest rho_inf at which rigid panels on clearance joints with contact damping (restitution < 1: the
#: Lankarani-Nikravesh hysteresis) have run through. Measured (``benchmarks/rho_inf_dissipation.py`` ->
#: ``rho_inf_dissipation.json``, K 0.5, theta_r 2.5 pi, 2 s): at rho_inf = 1 Newton fails with the contact damping
#: alone (at 1.53 s with dt 2e-5, 1.12 s with 1e-5) and with the defaults (friction too: 1.81 s, 0.97 s), not with
#: friction alone or with neither, not at 0.95; flexible panels run through at 1. What sets it: the damping's
#: coefficient K delta^1.5 0.75 (1 - c_e^2) / v_approach grows as the remembered approach speed falls to
#: Params.impact_velocity_floor (1e-3 m/s) in slow contacts; with that floor at 1e-2 m/s the contact damping alone runs
#: through at rho_inf 1 (same file). Without numerical damping (rho_inf -> 1: the trapezoidal rule, A- but not
#: L-stable) nothing damps such a stiff damper's unresolved mode (probable, not isolated further).
#: :func:`warn_undamped_contact` warns above it.
CONTACT_RHO_INF_MAX = 0.95


@dataclasses.dataclass(frozen=True)
class Config:
    """How to simulate (hashable, so it is a static argument of ``jax.jit``).

    system: ``"flexible"`` (panels are planar ANCF beams) or ``"rigid"`` (rigid NCF panels).
    joints: ``"clearance"`` (journal-bearing contact) or ``"ideal"`` (pinned revolute joints).
    n_panels: panels in the chain (seed: 2). n_elements: ANCF elements per panel (seed: 5).
    t_end: simulated time [s], a whole number of output intervals. dt: fixed time step [s], a whole
    fraction of the output interval; ``None`` (the default) takes :data:`DEFAULT_DT` of the model
    (2e-5 s with clearance joints; with ideal joints 5e-5 s flexible, 1e-4 s rigid), and
    :meth:`replace` of ``system`` or ``joints`` carries a dt left at its model default over to the new
    model's default. output_interval: sampling interval
    of the outputs [s]. refresh_interval: simulated time between refreshes of the Newton iteration
    matrix [s], a whole number of output intervals that divides t_end; ``None`` (the default) takes the
    longest such interval not above :data:`DEFAULT_REFRESH_INTERVAL` of the model (2 ms: 2 outputs of 1 ms where
    t_end is a whole number of them, else 1; rigid panels on ideal joints every output). It
    changes only how fast Newton converges, not what it converges to. Values that are not whole
    multiples (to 1e-9) are refused with the nearest valid ones, so the outputs are sampled where
    their times say.
    rho_inf: generalized-alpha spectral radius at infinite frequency (1 = no numerical damping; with ideal joints
    above :data:`IDEAL_JOINT_RHO_INF_MAX` the joint reactions are not trusted and Config warns).
    newton_iterations: (modified) Newton iterations every step takes; newton_max_iterations: the
    most a step may take while its last correction stays above newton_stop_tol (``None``, the default:
    :data:`DEFAULT_NEWTON_MAX_ITERATIONS` of the model, 50 for flexible panels on ideal joints, else 20; it follows
    :meth:`replace` of ``system`` or ``joints`` as dt does).
    newton_stop_tol: a step stops iterating once its last correction of every coordinate is at most
    this (m for positions, - for slopes). The default 1e-9 takes 1.01-1.13 iterations per step on average;
    against a converged reference it moves the flexible indices far less than their time-step error, and
    the chaotic rigid clearance-joint T_s, F_max and impulse sum within the spread a 1e-12 change of K makes
    (``benchmarks/results/newton_iterations.json``).
    newton_stop: what must fall below newton_stop_tol: ``"correction"`` (the default) the last correction;
    ``"contraction"`` the distance to the solution estimated from the contraction rate of the iterations
    (:class:`jaxarray.integrators.GeneralizedAlpha`), which often ends a step after one iteration where the
    correction rule takes two (an option under study, issue 14: ``benchmarks/batch_iterations.py``).
    newton_start: where a step's Newton iteration starts: ``"previous"`` (the default) the last step's acceleration
    and multipliers, or ``"extrapolated"`` (opt-in, issue 14) their linear extrapolation through the last two steps.
    The start changes how many iterations a step takes, not where they stop (``newton_stop``): in a batch of 25 over
    the seed's box, the first 2 s, the batch executes 1.39 iterations per step instead of 1.49
    (``benchmarks/results/batch_iterations_start_*.json``), ~5 % of the step's time
    (``benchmarks/results/newton_start_ab.json``). Not the default: the chaotic rigid clearance-joint peaks move with
    it, and one cross-program comparison of the suite then fell outside its round-off bound.
    newton_tol: largest accepted last Newton correction of a coordinate (m for positions, - for
    slopes); a step above it, or a non-finite state, marks the run as failed. Friction stick-slip
    transitions can hold Newton in a 2-cycle of ~5e-7 in a slope coordinate, and latch stop/hook contacts
    of a flexible panel's root slope (with free play) in one of up to 2.2e-6 (measured), below the
    default (1e-6 before issue 8).
    gauss_points: Gauss-Legendre points per ANCF element for the elastic forces.
    ccl: cable-loop form, ``"linear"`` (a linear spring-damper on the mismatch) or ``"cables"``
    (two tension-only cables with pretension; MODEL.md §7).
    settle_angle: the angle the stabilization time watches: ``"chord"`` (psi, MODEL.md §4),
    ``"hinge"`` (theta) or ``"absolute"`` (each panel chord's angle in space, hub rotation included).
    settle_measure: the "angle change" that must stay below ``settle_tolerance``: ``"lock"`` (the
    deviation from the lock angle, MODEL.md §4), ``"final"`` (from the run's final value) or
    ``"window"`` (the range over a sliding window of ``settle_window``).
    """

    system: Literal["flexible", "rigid"] = "flexible"
    joints: Literal["clearance", "ideal"] = "clearance"
    n_panels: int = 2
    n_elements: int = 5
    t_end: float = 8.0
    dt: float | None = None
    output_interval: float = 1.0e-3
    refresh_interval: float | None = None
    rho_inf: float = 0.8
    newton_iterations: int = 1
    newton_max_iterations: int | None = None
    newton_tol: float = 1.0e-5
    newton_stop_tol: float = 1.0e-9
    newton_stop: Literal["correction", "contraction"] = "correction"
    newton_start: Literal["previous", "extrapolated"] = "previous"
    gauss_points: int = 5
    ccl: Literal["linear", "cables"] = "linear"
    settle_angle: Literal["chord", "hinge", "absolute"] = "chord"
    settle_measure: Literal["lock", "final", "window"] = "lock"

    def __post_init__(self):
        if self.system not in ("flexible", "rigid"):
            raise InvalidParameterError(f"system = {self.system!r} must be 'flexible' or 'rigid'")
        if self.joints not in ("clearance", "ideal"):
            raise InvalidParameterError(f"joints = {self.joints!r} must be 'clearance' or 'ideal'")
        for name in (*_INTEGER_MINIMUM, *_REAL_FIELDS):  # NumPy scalars as Python numbers (one hash, one program)
            v = getattr(self, name)
            if v is None and (name in _MODEL_DEFAULTS or name == "refresh_interval"):
                continue
            kind = numbers.Integral if name in _INTEGER_MINIMUM else numbers.Real
            if isinstance(v, bool) or not isinstance(v, kind):
                need = "an integer" if kind is numbers.Integral else "a number"
                raise InvalidParameterError(f"{name} = {v!r} must be {need} (it is a {type(v).__name__})")
            object.__setattr__(self, name, int(v) if kind is numbers.Integral else float(v))
        for name, table in _MODEL_DEFAULTS.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, table[self.system, self.joints])
        for name, allowed in (("ccl", ("linear", "cables")), ("newton_stop", ("correction", "contraction")),
                              ("newton_start", ("previous", "extrapolated")),
                              ("settle_angle", ("chord", "hinge", "absolute")),
                              ("settle_measure", ("lock", "final", "window"))):
            if getattr(self, name) not in allowed:
                raise InvalidParameterError(f"{name} = {getattr(self, name)!r} must be one of {allowed}")
        positive = ("t_end", "dt", "output_interval", "newton_tol", "newton_stop_tol")
        for name in positive + (() if self.refresh_interval is None else ("refresh_interval",)):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):  # a float by now
                raise InvalidParameterError(f"{name} = {v!r} must be a finite number > 0")
        for name, lo in _INTEGER_MINIMUM.items():
            v = getattr(self, name)
            if v < lo:  # an int by now
                raise InvalidParameterError(f"{name} = {v!r} must be an integer >= {lo}")
        if self.newton_max_iterations < self.newton_iterations:
            raise InvalidParameterError(
                f"newton_max_iterations = {self.newton_max_iterations!r} must be >= "
                f"newton_iterations = {self.newton_iterations!r}"
            )
        if not (0.0 <= self.rho_inf <= 1.0):
            raise InvalidParameterError(f"rho_inf = {self.rho_inf!r} must be in [0, 1]")
        if self.joints == "ideal" and self.rho_inf > IDEAL_JOINT_RHO_INF_MAX:
            warnings.warn(
                f"rho_inf = {self.rho_inf!r} with ideal joints: above {IDEAL_JOINT_RHO_INF_MAX} the joint reactions "
                "(contact_force, F_max) are not damped and grow from round-off (rho_inf = 1: 31 kN at 4 s against "
                "211 N; benchmarks/results/rho_inf_reactions.json); the motion is unaffected", stacklevel=3)
        if self.dt > self.output_interval:
            raise InvalidParameterError(
                f"dt = {self.dt!r} must not exceed output_interval = {self.output_interval!r}"
            )
        if self.output_interval > self.t_end:
            raise InvalidParameterError(
                f"output_interval = {self.output_interval!r} must not exceed t_end = {self.t_end!r}"
            )
        _check_multiple("output_interval", self.output_interval, "dt", self.dt)
        _check_multiple("t_end", self.t_end, "output_interval", self.output_interval)
        if self.refresh_interval is not None:
            _check_multiple("refresh_interval", self.refresh_interval, "output_interval", self.output_interval)
            _check_multiple("t_end", self.t_end, "refresh_interval", self.refresh_interval)
        if self.n_steps > MAX_STEPS:
            raise InvalidParameterError(
                f"t_end / dt = {self.t_end!r} / {self.dt!r} is {self.n_steps:.3g} steps, more than {MAX_STEPS:.0e}"
            )

    @property
    def steps_per_output(self) -> int:
        """Time steps between two output samples."""
        return max(1, round(self.output_interval / self.dt))

    @property
    def n_outputs(self) -> int:
        """Output samples after the initial one (the run covers n_outputs * output_interval)."""
        return max(1, round(self.t_end / (self.steps_per_output * self.dt)))

    @property
    def outputs_per_refresh(self) -> int:
        """Output intervals between two refreshes of the iteration matrix (``refresh_interval``)."""
        if self.refresh_interval is not None:  # a whole multiple that divides t_end (checked)
            return round(self.refresh_interval / self.output_interval)
        longest = DEFAULT_REFRESH_INTERVAL[self.system, self.joints]
        most = max(1, math.floor(longest / self.output_interval * (1 + _MULTIPLE_RTOL)))
        return max(k for k in range(1, most + 1) if self.n_outputs % k == 0)

    @property
    def n_steps(self) -> int:
        return self.n_outputs * self.steps_per_output

    def replace(self, **changes) -> "Config":
        """A copy with ``changes``; a dt or newton_max_iterations at the old model's default follows a change of
        ``system`` or ``joints`` to the new model's default."""
        if {"system", "joints"} & set(changes):
            for name, table in _MODEL_DEFAULTS.items():
                if name not in changes and getattr(self, name) == table[self.system, self.joints]:
                    changes[name] = None
        return dataclasses.replace(self, **changes)


def warn_undamped_contact(config: Config, params: Params) -> None:
    """Warn when ``config`` runs rigid panels on clearance joints with contact damping (any design's restitution < 1)
    at a rho_inf above :data:`CONTACT_RHO_INF_MAX`, where such runs have failed Newton (flagged, not silent)."""
    if (config.system == "rigid" and config.joints == "clearance" and config.rho_inf > CONTACT_RHO_INF_MAX
            and np.any(np.asarray(params.restitution, dtype=float) < 1)):
        warnings.warn(
            f"rho_inf = {config.rho_inf!r} with rigid panels on clearance joints with contact damping (restitution "
            f"< 1): above {CONTACT_RHO_INF_MAX} the stiff contact damping is not damped numerically and such runs "
            "have failed Newton (rho_inf = 1: at 1.53 s with dt 2e-5, 1.12 s with 1e-5; the defaults, friction too: "
            "1.81 s, 0.97 s; benchmarks/results/rho_inf_dissipation.json); take rho_inf <= 0.95 or restitution = 1 "
            "(or raise impact_velocity_floor, which caps the damping of slow impacts: 1e-2 m/s ran through)",
            stacklevel=3)
