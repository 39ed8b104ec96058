"""jaxarray beside Exudyn: the same ideal-joint flexible hub-and-two-panel model in both codes, timed on one machine.

What it measures (issue 14, item 3):

1. Exudyn (``pip install exudyn``, 1.13): the ideal-joint flexible system of MODEL.md built from Exudyn's own
   items -- the hub an ``ObjectRigidBody2D``, each panel 5 ``ObjectANCFCable2D`` elements (6
   ``NodePoint2DSlope1`` nodes; panels share no nodes), the pinned joints two ``ObjectJointRevolute2D`` --
   and every mechanism of jaxarray's default system as one Python user function: the torsion springs with
   their preload, the linear closed cable loop, the latches (stop and hook with free play, depth-dependent
   damping, the same softplus corners) and the hub's attitude PD controller, as generalized forces
   ``T dtheta/dq`` on the hub angle and the panels' root and tip slopes (an ``ObjectGenericODE2`` with a
   force and an analytic Jacobian user function). The latch engagement flag is updated after every step
   (a post-step user function), as jaxarray does. Integrated by Exudyn's generalized-alpha (rho_inf 0.8,
   index-3 constraints, fixed step, no adaptive step, Newton to a relative residual of 1e-6, dense linear
   solver) at ``--dt`` (default 1e-4 s) over ``--t-end`` (default 8 s), with modified Newton (the faster) and
   with full Newton (Exudyn's default). Timed per design: the solve alone, build + solve, and the share of
   the solve spent in the Python user functions.
2. jaxarray: ``jaxarray.sweep`` of the 5 x 5 ``design_grid`` (default box), ``Config(system="flexible",
   joints="ideal")`` at dt 1e-4 s and at the package default dt of that model (5e-5 s), each the first call in this
   process (compile included; the persistent compilation cache is not enabled), over the default device set
   (one CPU device unless ``--devices`` forces more). A 1-ms sweep of the same designs is timed too, as an
   estimate of the compile time alone. The whole process is pinned to one CPU (``--pin-cpu``), so both codes
   get one core.
3. Agreement, for the ``--designs`` (default K = 0.2 N m/rad, theta_r = pi and K = 0.1, theta_r = 0.5 pi):
   hinge latch times (the step at which theta_i first reaches its lock angle, and the crossing interpolated
   within that step) and the hinge angles theta_1, theta_2 and the hub angle at a few times, Exudyn against
   ``jaxarray.simulate`` at the same dt; plus the latch times of the grid sweep against Exudyn's.

Parameters: the package default preset (``calibrated``; ``--params model`` for MODEL.md section 2's), every
form expressible in Exudyn. Not matched exactly (documented in the JSON): Exudyn's cable uses the axial
strain ``|r'| - 1`` and the curvature ``(r' x r'') / |r'|^2`` with 5 / 3 Gauss points, jaxarray Green strain
and ``(r' x r'') / |r'|^3`` with 5 / 5; both agree to first order in the strain (here ~1e-6).

Run (one heavy process at a time; the full run took 6 minutes on one core of a shared 2-core machine)::

    python benchmarks/exudyn_side_by_side.py              # 8 s at dt 1e-4 s -> results/exudyn_side_by_side.json
    python benchmarks/exudyn_side_by_side.py --quick      # 0.3 s horizon, for trying it (1-2 minutes)
    python benchmarks/exudyn_side_by_side.py --skip-sweeps --designs 0.2:1pi   # agreement only

Exudyn is not a dependency of jaxarray; install it with ``pip install -e ".[bench]"``. Timings on a
shared machine are only as good as its load: the JSON records the load average and the CPU time of each measurement.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import resource
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from machine import machine_info

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / "benchmarks" / "results" / "exudyn_side_by_side.json"
#: Times [s] at which the hinge angles of both codes are compared (those inside the horizon).
COMPARE_TIMES = (0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0)
QUICK_T_END = 0.3


# ---------------------------------------------------------------------------------------------------------------
# mechanism torques (jaxarray.mechanisms, written for scalars, with their derivatives)
# ---------------------------------------------------------------------------------------------------------------
def _softplus(z: float) -> float:
    return max(z, 0.0) + math.log1p(math.exp(-abs(z)))


def _sigmoid(z: float) -> float:
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


@dataclass(frozen=True)
class Mechanisms:
    """The mechanism values of one design as plain floats (jaxarray.Params + Design)."""

    stiffness: tuple[float, float]
    preload: tuple[float, float]
    lock: tuple[float, float]
    ccl_stiffness: float
    ccl_damping: float
    latch_stiffness: float
    latch_damping: float
    hook_stiffness: float
    hook_damping: float
    free_play: float
    depth: float
    width: float
    kp: float
    kd: float

    @classmethod
    def from_params(cls, params: Any, stiffness: float, residual_preload: float) -> Mechanisms:
        """From a jaxarray ``Params`` and a design (K [N m/rad], theta_r [rad])."""
        f = lambda x: float(np.asarray(x))  # noqa: E731
        ratio = [float(r) for r in np.asarray(params.spring_ratio)]
        lock = [float(a) for a in np.asarray(params.lock_angle)]
        if f(params.latch_overtravel) != 0.0 or f(params.latch_dwell) != 0.0:
            raise NotImplementedError("latch_overtravel / latch_dwell > 0 (hook engaging after the stop) is not "
                                      "built in the Exudyn model; the package defaults are 0")
        return cls(stiffness=(stiffness * ratio[0], stiffness * ratio[1]),
                   preload=(lock[0] + residual_preload, lock[1] + residual_preload), lock=(lock[0], lock[1]),
                   ccl_stiffness=f(params.ccl_stiffness), ccl_damping=f(params.ccl_damping),
                   latch_stiffness=f(params.latch_stiffness), latch_damping=f(params.latch_damping),
                   hook_stiffness=f(params.latch_stiffness) * f(params.hook_stiffness_ratio),
                   hook_damping=f(params.latch_damping) * f(params.hook_damping_ratio),
                   free_play=f(params.latch_free_play), depth=f(params.latch_damping_depth),
                   width=f(params.latch_width), kp=f(params.attitude_kp), kd=f(params.attitude_kd))

    def latch(self, i: int, theta: float, theta_dot: float) -> tuple[float, float, float]:
        """Engaged latch i (``jaxarray.mechanisms.latch_torque``, hooked = engaged): torque [N m] and its
        derivatives by theta and theta_dot."""
        w, d = self.width, self.depth
        x = theta - self.lock[i]
        zs, zh = x / w, (-x - self.free_play) / w
        stop, s = w * _softplus(zs), _sigmoid(zs)
        hook, h = w * _softplus(zh), _sigmoid(zh)
        ds, dh = s * (1.0 - s) / w, -h * (1.0 - h) / w          # d(step)/dx
        if d > 0.0:
            fs, fh = stop / (stop + d), hook / (hook + d)
            dfs, dfh = d / (stop + d) ** 2 * s, -d / (hook + d) ** 2 * h
        else:
            fs = fh = 1.0
            dfs = dfh = 0.0
        ks, cs, kh, ch = self.latch_stiffness, self.latch_damping, self.hook_stiffness, self.hook_damping
        tau = -ks * stop * s - cs * theta_dot * s * fs + kh * hook * h - ch * theta_dot * h * fh
        d_theta = (-ks * (s * s + stop * ds) - cs * theta_dot * (ds * fs + s * dfs)
                   + kh * (-h * h + hook * dh) - ch * theta_dot * (dh * fh + h * dfh))
        d_theta_dot = -cs * s * fs - ch * h * fh
        return tau, d_theta, d_theta_dot

    def hinge_torques(self, theta1: float, theta2: float, theta1_dot: float, theta2_dot: float,
                      engaged: list[bool]) -> tuple[float, float, list[list[float]], list[list[float]]]:
        """Springs + cable loop + latches on the hinge angles: torques tau_1, tau_2 [N m] and the 2 x 2
        derivatives d tau / d theta, d tau / d theta_dot (``jaxarray.system.ArraySystem._hinge_torques``)."""
        (k1, k2), (p1, p2) = self.stiffness, self.preload
        r = self.lock[0] / self.lock[1]
        kc, cc = self.ccl_stiffness, self.ccl_damping
        loop = kc * (theta1 - r * theta2) + cc * (theta1_dot - r * theta2_dot)
        tau1 = k1 * (p1 - theta1) - loop
        tau2 = k2 * (p2 - theta2) + r * loop
        a = [[-k1 - kc, r * kc], [r * kc, -k2 - r * r * kc]]
        b = [[-cc, r * cc], [r * cc, -r * r * cc]]
        if engaged[0]:
            t, dt, dtd = self.latch(0, theta1, theta1_dot)
            tau1 += t
            a[0][0] += dt
            b[0][0] += dtd
        if engaged[1]:
            t, dt, dtd = self.latch(1, theta2, theta2_dot)
            tau2 += t
            a[1][1] += dt
            b[1][1] += dtd
        return tau1, tau2, a, b


# ---------------------------------------------------------------------------------------------------------------
# hinge kinematics (jaxarray.system.ArraySystem.hinge_angles) on the 7 coordinates the mechanisms act on: the hub
# angle phi and the slopes dr/dx of panel 1's root, panel 1's tip and panel 2's root
# ---------------------------------------------------------------------------------------------------------------
PHI = 2
#: Positions of those 7 in the user object's coordinates: hub [x, y, phi], then three panel nodes [x, y, x', y'].
REDUCED = (PHI, 5, 6, 9, 10, 13, 14)
N_USER = 15


def hinge_kinematics(r: list[float], lock: tuple[float, float]) -> tuple[float, float, list[float], list[float]]:
    """theta_1, theta_2 [rad] and their gradients by r = [phi, s1, s1_tip, s2] (total coordinates): each angle
    is measured about a reference halfway to its lock angle, as jaxarray does."""
    phi, ax, ay, bx, by, cx, cy = r
    mid1, mid2 = 0.5 * lock[0], 0.5 * lock[1]
    a1 = phi - 0.5 * math.pi + mid1                                # hinge 1: folded at -pi/2, counter-clockwise
    ca, sa = math.cos(a1), math.sin(a1)
    theta1 = mid1 + math.atan2(ca * ay - sa * ax, ca * ax + sa * ay)
    c2, s2 = math.cos(math.pi - mid2), math.sin(math.pi - mid2)    # hinge 2: folded at pi, clockwise
    rx, ry = c2 * bx - s2 * by, s2 * bx + c2 * by
    theta2 = mid2 - math.atan2(rx * cy - ry * cx, rx * cx + ry * cy)
    na, nb, nc = ax * ax + ay * ay, bx * bx + by * by, cx * cx + cy * cy
    g1 = [-1.0, -ay / na, ax / na, 0.0, 0.0, 0.0, 0.0]
    g2 = [0.0, 0.0, 0.0, -by / nb, bx / nb, cy / nc, -cx / nc]
    return theta1, theta2, g1, g2


def _angle_hessian(x: float, y: float) -> np.ndarray:
    """Hessian of atan2(y, x) by (x, y)."""
    n2 = (x * x + y * y) ** 2
    return np.array([[2 * x * y, y * y - x * x], [y * y - x * x, -2 * x * y]]) / n2


def hinge_hessians(r: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """d2 theta_1 / dr2 and d2 theta_2 / dr2 (7 x 7)."""
    h1, h2 = np.zeros((7, 7)), np.zeros((7, 7))
    h1[1:3, 1:3] = _angle_hessian(r[1], r[2])
    h2[3:5, 3:5] = _angle_hessian(r[3], r[4])
    h2[5:7, 5:7] = -_angle_hessian(r[5], r[6])
    return h1, h2


# ---------------------------------------------------------------------------------------------------------------
# the Exudyn model
# ---------------------------------------------------------------------------------------------------------------
@dataclass
class ExudynRun:
    """One built Exudyn model and what its run records."""

    sc: Any
    mbs: Any
    settings: Any
    mech: Mechanisms
    dt: float
    n_steps: int
    engaged: list[bool] = field(default_factory=lambda: [False, False])
    latch_time: list[float] = field(default_factory=lambda: [math.nan, math.nan])
    latch_interp: list[float] = field(default_factory=lambda: [math.nan, math.nan])
    theta: np.ndarray | None = None   # (n_steps + 1, 2) hinge angles at every step [rad]
    phi: np.ndarray | None = None     # (n_steps + 1,) hub angle [rad]
    user_functions: dict[str, Callable[..., Any]] = field(default_factory=dict)   # force, jacobian (untimed)
    calls: dict[str, int] = field(default_factory=lambda: {"force": 0, "jacobian": 0, "post_step": 0})
    user_s: dict[str, float] = field(default_factory=lambda: {"force": 0.0, "jacobian": 0.0, "post_step": 0.0})

    def timed(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """fn, counting its calls and wall time under ``name`` (the Python share of the solve)."""
        clock = time.perf_counter

        def wrapper(*args: Any) -> Any:
            t0 = clock()
            out = fn(*args)
            self.user_s[name] += clock() - t0
            self.calls[name] += 1
            return out

        return wrapper


def build_exudyn(params: Any, stiffness: float, residual_preload: float, t_end: float, dt: float,
                 n_elements: int = 5, newton_rtol: float = 1e-6, modified_newton: bool = True,
                 linear_solver: str = "EXUdense") -> ExudynRun:
    """Build the ideal-joint flexible array in Exudyn for one design; returns the model, ready to solve."""
    import exudyn as exu
    from exudyn.itemInterface import (
        MarkerBodyPosition,
        MarkerNodePosition,
        NodePoint2DSlope1,
        NodeRigidBody2D,
        ObjectANCFCable2D,
        ObjectGenericODE2,
        ObjectJointRevolute2D,
        ObjectRigidBody2D,
    )

    f = lambda x: float(np.asarray(x))  # noqa: E731
    mech = Mechanisms.from_params(params, stiffness, residual_preload)
    side, length = f(params.hub_side), f(params.panel_length)
    area = f(params.panel_width) * f(params.panel_thickness)
    inertia = f(params.panel_width) * f(params.panel_thickness) ** 3 / 12.0
    ea, ei = f(params.panel_modulus) * area, f(params.panel_modulus) * inertia
    eta = f(params.panel_damping)
    rho_a = f(params.panel_density) * area
    le = length / n_elements

    sc = exu.SystemContainer()
    mbs = sc.AddSystem()
    n_hub = mbs.AddNode(NodeRigidBody2D(referenceCoordinates=[0.0, 0.0, 0.0]))
    o_hub = mbs.AddObject(ObjectRigidBody2D(mass=f(params.hub_mass), inertia=f(params.hub_inertia),
                                            nodeNumber=n_hub))
    # folded (MODEL.md section 2): panel 1 hangs from (side/2, side/2) along -y, panel 2 back along +y
    root = np.array([side / 2, side / 2])
    panels = []
    for direction in (np.array([0.0, -1.0]), np.array([0.0, 1.0])):
        nodes = [mbs.AddNode(NodePoint2DSlope1(referenceCoordinates=[*(root + k * le * direction), *direction]))
                 for k in range(n_elements + 1)]
        for k in range(n_elements):
            mbs.AddObject(ObjectANCFCable2D(nodeNumbers=[nodes[k], nodes[k + 1]], length=le, massPerLength=rho_a,
                                            bendingStiffness=ei, axialStiffness=ea, bendingDamping=ei * eta,
                                            axialDamping=ea * eta))
        panels.append(nodes)
        root = root + length * direction
    m_bearing = mbs.AddMarker(MarkerBodyPosition(bodyNumber=o_hub, localPosition=[side / 2, side / 2, 0.0]))
    mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[m_bearing, mbs.AddMarker(MarkerNodePosition(
        nodeNumber=panels[0][0]))]))
    mbs.AddObject(ObjectJointRevolute2D(markerNumbers=[mbs.AddMarker(MarkerNodePosition(nodeNumber=panels[0][-1])),
                                                       mbs.AddMarker(MarkerNodePosition(nodeNumber=panels[1][0]))]))

    user_nodes = [n_hub, panels[0][0], panels[0][-1], panels[1][0]]
    ref = np.concatenate([np.asarray(mbs.GetNodeParameter(n, "referenceCoordinates"), float) for n in user_nodes])
    n_steps = round(t_end / dt)
    run = ExudynRun(sc=sc, mbs=mbs, settings=None, mech=mech, dt=dt, n_steps=n_steps,
                    theta=np.full((n_steps + 1, 2), np.nan), phi=np.full(n_steps + 1, np.nan))

    lock, kp, kd, engaged = mech.lock, mech.kp, mech.kd, run.engaged
    ref_r = [float(ref[i]) for i in REDUCED]
    reduced = list(REDUCED)
    block = np.ix_(reduced, reduced)

    def force(mbs_, t, item, q, q_t):
        """Generalized forces sum_i tau_i dtheta_i/dq + the controller's torque on phi."""
        # Exudyn passes q, q_t as lists (displacements from the reference coordinates)
        r = [a + q[i] for a, i in zip(ref_r, REDUCED, strict=True)]
        v = [q_t[i] for i in REDUCED]
        th1, th2, g1, g2 = hinge_kinematics(r, lock)
        thd1 = sum(x * y for x, y in zip(g1, v, strict=True))
        thd2 = sum(x * y for x, y in zip(g2, v, strict=True))
        t1, t2, _, _ = mech.hinge_torques(th1, th2, thd1, thd2, engaged)
        out = np.zeros(N_USER)
        out[reduced] = [t1 * x + t2 * y for x, y in zip(g1, g2, strict=True)]
        out[PHI] -= kp * r[0] + kd * v[0]
        return out

    def jacobian(mbs_, t, item, q, q_t, f_ode2, f_ode2_t):
        """Jacobian of the left-hand side, -(f_ode2 dQ/dq + f_ode2_t dQ/dq_t), analytic."""
        r = [a + q[i] for a, i in zip(ref_r, REDUCED, strict=True)]
        v = np.asarray(q_t)[reduced]
        th1, th2, g1, g2 = hinge_kinematics(r, lock)
        g = np.array([g1, g2])
        thd = g @ v
        t1, t2, a, b = mech.hinge_torques(th1, th2, float(thd[0]), float(thd[1]), engaged)
        h1, h2 = hinge_hessians(r)
        gb = g.T @ np.array(b)
        dq = g.T @ np.array(a) @ g + gb @ np.stack([h1 @ v, h2 @ v]) + t1 * h1 + t2 * h2
        dv = gb @ g
        dq[0, 0] -= kp
        dv[0, 0] -= kd
        out = np.zeros((N_USER, N_USER))
        out[block] = -(f_ode2 * dq + f_ode2_t * dv)
        return out

    run.user_functions.update(force=force, jacobian=jacobian)
    mbs.AddObject(ObjectGenericODE2(nodeNumbers=user_nodes, massMatrix=np.zeros((N_USER, N_USER)),
                                    forceUserFunction=run.timed("force", force),
                                    jacobianUserFunction=run.timed("jacobian", jacobian)))

    glob: list[int] = []   # global ODE2 indices of the 7 reduced coordinates, known after Assemble

    def post_step(mbs_, t):
        """After a converged step ending at t: record theta and phi, engage latches (jaxarray's update)."""
        total = mbs_.systemData.GetODE2CoordinatesTotal()
        r = [float(total[i]) for i in glob]
        th1, th2, _, _ = hinge_kinematics(r, lock)
        k = round(t / dt)
        if 0 <= k <= n_steps:
            run.theta[k] = (th1, th2)
            run.phi[k] = r[0]
        for i, theta in enumerate((th1, th2)):
            if not engaged[i] and theta >= lock[i]:
                engaged[i] = True
                run.latch_time[i] = t
                prev = run.theta[k - 1, i] if k >= 1 else math.nan
                frac = (lock[i] - prev) / (theta - prev) if theta != prev else 1.0
                run.latch_interp[i] = t - dt + min(max(frac, 0.0), 1.0) * dt
        return True

    mbs.SetPostStepUserFunction(run.timed("post_step", post_step))
    mbs.Assemble()
    index = [mbs.GetNodeODE2Index(n) for n in user_nodes]
    glob += [index[0] + PHI] + [index[k] + j for k in (1, 2, 3) for j in (2, 3)]
    r0 = [float(x) for x in mbs.systemData.GetODE2CoordinatesTotal()[glob]]
    th1, th2, _, _ = hinge_kinematics(r0, lock)
    run.theta[0] = (th1, th2)
    run.phi[0] = r0[0]

    s = exu.SimulationSettings()
    ti = s.timeIntegration
    ti.numberOfSteps = n_steps
    ti.startTime = 0.0
    ti.endTime = n_steps * dt
    ti.adaptiveStep = False
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = f(0.8)
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.generalizedAlpha.useIndex2Constraints = False
    ti.generalizedAlpha.useNewmark = False
    ti.newton.useModifiedNewton = modified_newton
    ti.newton.relativeTolerance = newton_rtol
    s.solution.file.write = False
    s.solution.sensors.active = False
    s.solution.restart.write = False
    s.show.statistics = False
    s.show.computationTime = False
    s.linearSolver.solverType = getattr(exu.LinearSolverType, linear_solver)
    s.parallel.numberOfThreads = 1
    run.settings = s
    return run


def solve_exudyn(run: ExudynRun) -> float:
    """Solve the built model; returns the wall time [s]."""
    t0 = time.perf_counter()
    ok = run.mbs.SolveDynamic(simulationSettings=run.settings)
    wall = time.perf_counter() - t0
    if ok is False:
        raise RuntimeError("Exudyn's SolveDynamic failed")
    return wall


def time_exudyn(params: Any, stiffness: float, residual_preload: float, t_end: float, dt: float, newton: str,
                rtol: float, linear_solver: str) -> tuple[dict[str, Any], ExudynRun]:
    """Build and solve one Exudyn run; returns its timings and latch times, and the run."""
    t0 = time.perf_counter()
    run = build_exudyn(params, stiffness, residual_preload, t_end, dt, newton_rtol=rtol,
                       modified_newton=newton == "modified", linear_solver=linear_solver)
    build_s = time.perf_counter() - t0
    c0 = _cpu_s()
    solve_s = solve_exudyn(run)
    cpu_s = _cpu_s() - c0
    row = dict(stiffness=stiffness, residual_preload=residual_preload, dt=dt, t_end=t_end, newton=newton,
               linear_solver=linear_solver, n_steps=run.n_steps, build_s=build_s, solve_s=solve_s,
               build_and_solve_s=build_s + solve_s, solve_cpu_s=cpu_s, cpu_utilization=cpu_s / solve_s,
               load_average_after=list(os.getloadavg()), user_function_calls=dict(run.calls),
               user_function_s=sum(run.user_s.values()), user_function_s_by_kind=dict(run.user_s),
               latch_time=run.latch_time, latch_time_interpolated=run.latch_interp)
    return row, run


# ---------------------------------------------------------------------------------------------------------------
# jaxarray
# ---------------------------------------------------------------------------------------------------------------
def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    """fn() -> (its value, wall time [s], CPU utilization (user + sys) / wall)."""
    c0, t0 = _cpu_s(), time.perf_counter()
    value = fn()
    wall = time.perf_counter() - t0
    return value, wall, (_cpu_s() - c0) / max(wall, 1e-12)


def jax_sweep(params: Any, dt: float, t_end: float, grid: tuple[int, int] = (5, 5)) -> dict[str, Any]:
    """Time ``jaxarray.sweep`` of the ideal-joint flexible system over ``design_grid(shape=grid)``, compile
    included (the first call of this configuration in the process); returns timings and per-design results."""
    import jaxarray as ja

    designs = ja.design_grid(shape=grid)
    config = ja.Config(system="flexible", joints="ideal", dt=dt, t_end=t_end)
    res, wall, util = _timed(lambda: ja.sweep(params, designs, config, progress=False, grid_shape=grid))
    n = int(np.size(designs.stiffness))
    return dict(dt=dt, t_end=t_end, n_designs=n, n_steps=config.n_steps, wall_s=wall, per_design_s=wall / n,
                cpu_s=util * wall, cpu_utilization=util, load_average_after=list(os.getloadavg()),
                sweep_wall_s=res.meta["wall_time_s"], n_devices=res.meta["n_devices"],
                newton_iterations_mean=float(np.mean(res.newton_iterations)),
                chunk_size=res.meta["chunk_size"], n_failed=int(np.sum((res.status & 1) != 0)),
                stiffness=np.asarray(designs.stiffness).tolist(),
                residual_preload=np.asarray(designs.residual_preload).tolist(),
                hinge_latch_time=np.asarray(res.hinge_latch_time).tolist(),
                latch_time=np.asarray(res.indices["latch_time"]).tolist())


def jax_reference(params: Any, stiffness: float, residual_preload: float, dt: float,
                  t_end: float) -> dict[str, Any]:
    """One ``jaxarray.simulate`` run at dt (the interpolated latch crossings on, ``softmax_temperature``)."""
    import jax

    import jaxarray as ja

    config = ja.Config(system="flexible", joints="ideal", dt=dt, t_end=t_end)
    design = ja.Design(stiffness=stiffness, residual_preload=residual_preload)
    r, wall, _ = _timed(lambda: jax.block_until_ready(ja.simulate(params, design, config, softmax_temperature=1e-3)))
    return dict(wall_s=wall, t=np.asarray(r.t), theta=np.asarray(r.theta), phi=np.asarray(r.phi),
                latch_time=np.asarray(r.latch_time).tolist(),
                latch_time_interpolated=np.asarray(r.latch_time_interpolated).tolist(), failed=bool(r.failed),
                newton_correction=float(r.newton_correction))


# ---------------------------------------------------------------------------------------------------------------
# comparison, machine, output
# ---------------------------------------------------------------------------------------------------------------
def compare(ex: ExudynRun, ref: dict[str, Any], t_end: float) -> dict[str, Any]:
    """Latch-time and angle differences, Exudyn minus jaxarray."""
    times = [t for t in COMPARE_TIMES if t <= t_end + 1e-12] or [t_end]
    rows = []
    for t in times:
        k_ex = round(t / ex.dt)
        k_ja = int(np.argmin(np.abs(ref["t"] - t)))
        rows.append(dict(t=t, theta_exudyn=ex.theta[k_ex].tolist(), theta_jaxarray=ref["theta"][k_ja].tolist(),
                         theta_diff=(ex.theta[k_ex] - ref["theta"][k_ja]).tolist(),
                         phi_exudyn=float(ex.phi[k_ex]), phi_jaxarray=float(ref["phi"][k_ja]),
                         phi_diff=float(ex.phi[k_ex] - ref["phi"][k_ja])))
    stride = round((ref["t"][1] - ref["t"][0]) / ex.dt)
    ex_theta = ex.theta[::stride][: len(ref["t"])]
    diff = ex_theta - ref["theta"][: len(ex_theta)]
    d = lambda a, b: [x - y for x, y in zip(a, b, strict=True)]  # noqa: E731
    return dict(latch_time_exudyn=list(ex.latch_time), latch_time_jaxarray=ref["latch_time"],
                latch_time_diff=d(ex.latch_time, ref["latch_time"]),
                latch_time_interpolated_exudyn=list(ex.latch_interp),
                latch_time_interpolated_jaxarray=ref["latch_time_interpolated"],
                latch_time_interpolated_diff=d(ex.latch_interp, ref["latch_time_interpolated"]),
                theta_max_abs_diff_rad=np.nanmax(np.abs(diff), axis=0).tolist(),
                theta_rms_diff_rad=np.sqrt(np.nanmean(diff**2, axis=0)).tolist(),
                at_times=rows)


def exudyn_machine_info() -> dict[str, Any]:
    """:func:`machine.machine_info` plus the CPU affinity and the jaxarray, Exudyn and cache settings."""
    import exudyn
    import jax

    import jaxarray

    return machine_info(cpu_affinity=sorted(os.sched_getaffinity(0)), jaxarray=jaxarray.__version__,
                        exudyn=exudyn.__version__, jax_compilation_cache_dir=jax.config.jax_compilation_cache_dir)


def _parse_design(text: str) -> tuple[float, float]:
    """``K:THETA_R`` with THETA_R in radians or a multiple of pi (``1pi``, ``0.5pi``)."""
    k, _, th = text.partition(":")
    th = th.strip().lower().replace("*", "")
    theta = float(th[:-2] or 1.0) * math.pi if th.endswith("pi") else float(th)
    return float(k), theta


def _fmt(values: list[float]) -> str:
    return "[" + ", ".join(f"{float(v):.3g}" for v in values) + "]"


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    return x


def _write(path: Path, data: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=1) + "\n")
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n\n".join(__doc__.split("\n\n")[1:]))
    ap.add_argument("--t-end", type=float, default=8.0, help="simulated time [s] (default 8)")
    ap.add_argument("--dt", type=float, default=1e-4, help="Exudyn's time step, and jaxarray's first sweep's [s] "
                                                           "(default 1e-4)")
    ap.add_argument("--jax-dts", default="", help="comma-separated jaxarray sweep time steps (default: --dt and the "
                                                   "package default dt)")
    ap.add_argument("--quick", action="store_true", help=f"short horizon ({QUICK_T_END} s) for trying it; results "
                                                         "go to exudyn_side_by_side_quick.json unless --out")
    ap.add_argument("--designs", default="0.2:1pi,0.1:0.5pi",
                    help="designs K:THETA_R run in Exudyn and compared (default 0.2:1pi,0.1:0.5pi)")
    ap.add_argument("--params", default=None, help="jaxarray preset or TOML file (default: the package default, "
                                                   "Params())")
    ap.add_argument("--grid", default="5x5", help="jaxarray sweep grid over design_grid's box (default 5x5)")
    ap.add_argument("--devices", type=int, default=None,
                    help="force this many XLA host devices for the sweeps (default: JAX's default, one CPU)")
    ap.add_argument("--exudyn-rtol", type=float, default=1e-6, help="Exudyn Newton relative tolerance (default 1e-6)")
    ap.add_argument("--newton", default="modified,full",
                    help="Exudyn Newton variants run for every design, the first one compared with jaxarray "
                         "(default modified,full)")
    ap.add_argument("--linear-solver", default="EXUdense", choices=("EXUdense", "EigenDense", "EigenSparse"),
                    help="Exudyn linear solver (default EXUdense, Exudyn's default)")
    ap.add_argument("--skip-sweeps", action="store_true", help="skip the jaxarray grid sweeps")
    ap.add_argument("--skip-compile-estimate", action="store_true", help="skip the 1-ms compile-only sweep")
    ap.add_argument("--pin-cpu", default="last",
                    help="run the whole benchmark on this one CPU (os.sched_setaffinity, before JAX starts its "
                         "threads): a CPU number, 'last' (default: the last usable CPU) or 'none'. On a shared "
                         "machine an unpinned multi-threaded XLA runtime slowed the same sweep by up to 30x; "
                         "pinned, both codes run on one core (Exudyn is single-threaded)")
    ap.add_argument("--out", type=Path, default=None, help=f"JSON output (default {DEFAULT_OUT.relative_to(ROOT)})")
    args = ap.parse_args(argv)

    if args.pin_cpu != "none":
        cpu = max(os.sched_getaffinity(0)) if args.pin_cpu == "last" else int(args.pin_cpu)
        os.sched_setaffinity(0, {cpu})
    if args.devices is not None:
        flags = re.sub(r"--xla_force_host_platform_device_count=\S+", "", os.environ.get("XLA_FLAGS", ""))
        os.environ["XLA_FLAGS"] = f"{flags.strip()} --xla_force_host_platform_device_count={args.devices}".strip()
    import jaxarray as ja

    t_end = QUICK_T_END if args.quick else args.t_end
    out = args.out or (DEFAULT_OUT.with_name("exudyn_side_by_side_quick.json") if args.quick else DEFAULT_OUT)
    params = ja.Params() if args.params is None else ja.load_params(args.params)[0]
    preset = "package default (Params(), = preset 'calibrated')" if args.params is None else args.params
    default_dt = ja.Config(system="flexible", joints="ideal").dt
    jax_dts = [float(x) for x in args.jax_dts.split(",") if x.strip()] or sorted({args.dt, default_dt}, reverse=True)
    grid = tuple(int(x) for x in args.grid.lower().split("x"))
    designs = [_parse_design(d) for d in args.designs.split(",") if d.strip()]
    variants = [v.strip() for v in args.newton.split(",") if v.strip()]
    if not variants or any(v not in ("modified", "full") for v in variants):
        ap.error(f"--newton {args.newton!r}: a comma-separated list of 'modified' and 'full'")
    data: dict[str, Any] = dict(
        benchmark="exudyn_side_by_side", issue="14 item 3", started=time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        command=" ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
        machine=exudyn_machine_info(),
        settings=dict(t_end=t_end, exudyn_dt=args.dt, jax_dts=jax_dts, params=preset, params_values=params.as_dict(),
                      system="flexible", joints="ideal", n_elements=5, rho_inf=0.8, grid=list(grid),
                      exudyn=dict(integrator="generalized-alpha, index-3 constraints, fixed step (adaptiveStep off)",
                                  newton_variants=variants, newton_relative_tolerance=args.exudyn_rtol,
                                  linear_solver=args.linear_solver,
                                  threads=1, mechanisms="Python user functions (force + analytic Jacobian)"),
                      jaxarray_config=dict(system="flexible", joints="ideal", newton_iterations=ja.Config().
                                           newton_iterations, output_interval=ja.Config().output_interval)),
        model_differences=[
            "ANCF strain measures: Exudyn axial strain |r'|-1 and curvature (r' x r'')/|r'|^2 (5 and 3 Gauss points "
            "per element); jaxarray Green strain (|r'|^2-1)/2 and (r' x r'')/|r'|^3 (5 and 5); equal to first "
            "order in the strain. Kelvin-Voigt damping as Exudyn's axial/bending damping EA*eta, EI*eta.",
            "hub: Exudyn RigidBody2D (x, y, phi) vs jaxarray NCF (2 points + 1 constraint): same mass and inertia.",
            "Newton: Exudyn iterates to its tolerance; jaxarray takes a fixed 3 modified-Newton iterations per step.",
        ],
        exudyn=[], jaxarray_sweeps=[], agreement=[])
    _write(out, data)
    t_start = time.perf_counter()

    for k, th in designs:
        runs = {}
        for variant in variants:
            print(f"Exudyn K={k:g} theta_r={th / math.pi:g}pi, {t_end:g} s at dt {args.dt:g}, {variant} Newton ...",
                  flush=True)
            row, runs[variant] = time_exudyn(params, k, th, t_end, args.dt, variant, args.exudyn_rtol,
                                             args.linear_solver)
            print(f"  build {row['build_s']:.3f} s, solve {row['solve_s']:.1f} s (Python user functions "
                  f"{row['user_function_s']:.1f} s), latch {row['latch_time']}", flush=True)
            data["exudyn"].append(row)
            _write(out, data)
        ref = jax_reference(params, k, th, args.dt, t_end)
        for variant, run in runs.items():
            agree = dict(stiffness=k, residual_preload=th, dt=args.dt, exudyn_newton=variant,
                         jaxarray_simulate_wall_s=ref["wall_s"], jaxarray_failed=ref["failed"],
                         jaxarray_newton_correction=ref["newton_correction"], **compare(run, ref, t_end))
            print(f"  {variant} Newton vs jaxarray.simulate: latch time diff {_fmt(agree['latch_time_diff'])} s, "
                  f"interpolated {_fmt(agree['latch_time_interpolated_diff'])} s; max |theta diff| "
                  f"{_fmt(agree['theta_max_abs_diff_rad'])} rad", flush=True)
            data["agreement"].append(agree)
        _write(out, data)

    if not args.skip_sweeps:
        if not args.skip_compile_estimate:
            est = jax_sweep(params, jax_dts[0], ja.Config().output_interval, grid)
            data["jaxarray_compile_estimate"] = dict(
                note="the same sweep over one output interval (1 ms): almost all compile", dt=est["dt"],
                t_end=est["t_end"], wall_s=est["wall_s"])
            _write(out, data)
        for dt in jax_dts:
            print(f"jaxarray sweep {grid[0]}x{grid[1]}, {t_end:g} s at dt {dt:g} (compile included) ...", flush=True)
            row = jax_sweep(params, dt, t_end, grid)
            print(f"  {row['wall_s']:.1f} s, {row['per_design_s']:.2f} s per design", flush=True)
            data["jaxarray_sweeps"].append(row)
            _write(out, data)
        # the sweep's latch times at the Exudyn designs (when they are grid points)
        for row in data["jaxarray_sweeps"]:
            for ex in data["exudyn"]:
                if not math.isclose(row["dt"], ex["dt"]):
                    continue
                for i, (k, th) in enumerate(zip(row["stiffness"], row["residual_preload"], strict=True)):
                    if math.isclose(k, ex["stiffness"]) and math.isclose(th, ex["residual_preload"]):
                        ex["sweep_hinge_latch_time"] = row["hinge_latch_time"][i]
                        ex["sweep_latch_time_diff"] = [a - b for a, b in zip(ex["latch_time"],
                                                                             row["hinge_latch_time"][i], strict=True)]

    summary: dict[str, Any] = {}
    for variant in variants:
        rows = [r for r in data["exudyn"] if r["newton"] == variant]
        if not rows:
            continue
        solve = float(np.mean([r["solve_s"] for r in rows]))
        both = float(np.mean([r["build_and_solve_s"] for r in rows]))
        summary[f"exudyn_{variant}_newton_solve_s_per_run"] = solve
        summary[f"exudyn_{variant}_newton_build_and_solve_s_per_run"] = both
        summary[f"exudyn_{variant}_newton_user_function_share"] = float(np.mean([r["user_function_s"] / r["solve_s"]
                                                                                 for r in rows]))
        for row in data["jaxarray_sweeps"]:
            summary[f"exudyn_{variant}_solve_over_jaxarray_dt_{row['dt']:g}"] = solve / row["per_design_s"]
            summary[f"exudyn_{variant}_build_and_solve_over_jaxarray_dt_{row['dt']:g}"] = both / row["per_design_s"]
    for row in data["jaxarray_sweeps"]:
        summary[f"jaxarray_sweep_per_design_s_dt_{row['dt']:g}"] = row["per_design_s"]
    if data["agreement"]:
        for key in ("latch_time_diff", "latch_time_interpolated_diff", "theta_max_abs_diff_rad"):
            summary[f"max_abs_{key}"] = float(np.nanmax(np.abs([a[key] for a in data["agreement"]])))
    sweep_diffs = [r["sweep_latch_time_diff"] for r in data["exudyn"] if "sweep_latch_time_diff" in r]
    if sweep_diffs:
        summary["max_abs_sweep_latch_time_diff"] = float(np.nanmax(np.abs(sweep_diffs)))
    data["summary"] = summary
    data["machine"]["load_average_at_end"] = list(os.getloadavg())
    data["total_wall_s"] = time.perf_counter() - t_start
    _write(out, data)
    print(json.dumps(_jsonable(summary), indent=1))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
