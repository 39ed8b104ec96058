"""The assembled array: a chain hub -> panel 1 -> ... -> panel n, from a :class:`Config`.

Coordinates ``q`` stack the bodies' own coordinates (hub NCF 4, then each panel); bodies share
none (MODEL.md §1). Hinge k joins panel k's root to its parent (the hub's bearing point for
k = 0, panel k-1's tip otherwise); each hinge carries a torsion spring and a latch, each pair
of neighbouring hinges a cable loop, and the hub an attitude controller.

Every joint and mechanism force is written in a small vector of *interface coordinates*
``s(q)``: per clearance joint the eccentricity e (2) and the slip coordinate
``R_J alpha_J - R_B alpha_B`` of the journal and bearing angles (conjugate to the friction force),
then the hinge angles theta (one per hinge), then the hub angle phi. The system's force is
``Q = Q_internal(q, v) + ds/dq^T f(s, s_dot)``; the integrator uses the same split to keep the
mechanism part of its iteration matrix as a low-rank term.
"""

from __future__ import annotations

import math

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float

from .bodies import AbstractPanel, ANCFPanel, NCFHub, NCFPanel
from .bodies.ncf import R90
from .config import Config
from .joints import (
    clearance_force_jacobian,
    contact_potential,
    ideal_joint_constraint,
    slip_force,
    slip_rate,
    update_impact_velocity,
)
from .mechanisms import (
    attitude_potential,
    attitude_torque,
    ccl_potential,
    ccl_torques,
    latch_potential,
    latch_torque,
    spring_potential,
    spring_torque,
)
from .params import Design, Params
from .smoothing import angle_between, direction_angle, rotate

JOINT_COORDS = 3
"""Interface coordinates per clearance joint: the eccentricity (2) and the slip coordinate."""


class MechanismState(eqx.Module):
    """Discrete states carried from step to step.

    engaged: the hinge has reached its stop (persistent; the stop acts from then on). hooked: the
    latch pin has dropped in (persistent; the hook acts from then on): the hinge got
    ``latch_overtravel`` past its lock angle and stayed there ``latch_dwell`` (both 0 by default, so
    hooked = engaged). dwell: time the hinge has stayed at or past that angle without a break [s].
    latch_time: time each latch hooked [s] (NaN before). approach_speed: Lankarani-Nikravesh
    impact-velocity memory per clearance joint [m/s].
    """

    engaged: Bool[Array, " h"]
    hooked: Bool[Array, " h"]
    dwell: Float[Array, " h"]
    latch_time: Float[Array, " h"]
    approach_speed: Float[Array, " j"]


class MechanismOutput(eqx.Module):
    """Interface forces and the per-step quantities the outputs record."""

    f: Float[Array, " r"]
    contact_normal: Float[Array, " j"]
    lock_torque: Float[Array, " h"]
    ccl_torque: Float[Array, " l"]


class ArraySystem(eqx.Module):
    """The deployable array of ``config``: layout, mass matrix, forces, constraints, energy."""

    config: Config = eqx.field(static=True)
    panels: tuple[AbstractPanel, ...]

    def __init__(self, config: Config):
        self.config = config
        if config.system == "flexible":
            panel = ANCFPanel(n_elements=config.n_elements, n_gauss=config.gauss_points)
        else:
            panel = NCFPanel()
        self.panels = tuple(panel for _ in range(config.n_panels))

    # ---- layout -------------------------------------------------------------------------
    @property
    def n_hinges(self) -> int:
        return self.config.n_panels

    @property
    def clearance(self) -> bool:
        return self.config.joints == "clearance"

    @property
    def cables(self) -> bool:
        """Cable loop of two tension-only cables (else the linear loop)."""
        return self.config.ccl == "cables"

    @property
    def n_fast(self) -> int:
        """Interface coordinates whose Jacobian block is re-evaluated at every Newton iteration: the
        clearance joints' and the hinge angles' (latch stops, hooks and cables switch within a step)."""
        return JOINT_COORDS * self.n_clearance + self.n_hinges

    @property
    def kkt_blocks(self) -> tuple[tuple[int, int, int], ...] | None:
        """Independent blocks of the refreshed iteration matrix (integrator ``Blocks``): with clearance joints the
        bodies share no coordinates, constraints or slow interface terms (the hub controller acts on the hub
        alone), so the hub and the identical panels are blocks; ideal joints couple all of them (None)."""
        if not self.clearance:
            return None
        panel = self.panels[0]
        return ((NCFHub.n_coords, NCFHub.n_constraints, 1), (panel.n_coords, panel.n_constraints, self.n_hinges))

    @property
    def body_blocks(self) -> tuple[tuple[int, int], ...]:
        """Independent blocks of the bodies' part of the refreshed iteration matrix (integrator
        ``CoordinateBlocks``): mass, internal forces and the hub controller act on one body each, so the hub and
        the identical panels are blocks whatever the joints; ideal joints' constraints couple them."""
        return ((NCFHub.n_coords, 1), (self.panels[0].n_coords, self.n_hinges))

    @property
    def n_clearance(self) -> int:
        return self.n_hinges if self.clearance else 0

    @property
    def offsets(self) -> tuple[int, ...]:
        off = [NCFHub.n_coords]
        for p in self.panels:
            off.append(off[-1] + p.n_coords)
        return tuple(off)

    @property
    def n_coords(self) -> int:
        return self.offsets[-1]

    @property
    def n_constraints(self) -> int:
        ideal = 0 if self.clearance else 2 * self.n_hinges
        return NCFHub.n_constraints + sum(p.n_constraints for p in self.panels) + ideal

    @property
    def n_interface(self) -> int:
        return JOINT_COORDS * self.n_clearance + self.n_hinges + 1

    def panel_coords(self, q: Array, k: int) -> Array:
        """Panel k's coordinates within the system's q."""
        off = self.offsets
        return q[off[k]:off[k + 1]]

    # ---- geometry (MODEL.md §2, "Geometry") --------------------------------------------
    @staticmethod
    def fold_angle(k: int) -> float:
        """Angle from the parent's direction to panel k's root direction when folded [rad]."""
        return -0.5 * math.pi if k == 0 else math.pi

    @staticmethod
    def hinge_sign(k: int) -> float:
        """+1 when panel k deploys counter-clockwise relative to its parent (accordion fold)."""
        return 1.0 if k % 2 == 0 else -1.0

    @staticmethod
    def bearing_local(params: Params) -> Float[Array, "2"]:
        """Hinge 1's bearing on the hub, in hub coordinates: the corner (side/2, side/2) [m]."""
        return jnp.stack([params.hub_side / 2, params.hub_side / 2])

    def initial_coords(self, params: Params) -> Float[Array, " n"]:
        """Folded, undeformed, journals centred (MODEL.md §2)."""
        q_hub = NCFHub.initial_coords(params, jnp.zeros(2), jnp.zeros(()))
        parts = [q_hub]
        root = NCFHub.point(q_hub, self.bearing_local(params), params)
        direction = NCFHub.axis(q_hub) / (params.hub_side / 2)
        for k, panel in enumerate(self.panels):
            direction = rotate(direction, self.fold_angle(k))
            qk = panel.initial_coords(root, direction, params)
            parts.append(qk)
            root, _ = panel.tip(qk)
        return jnp.concatenate(parts)

    def mass_matrix(self, params: Params) -> Float[Array, "n n"]:
        blocks = [NCFHub.mass_matrix(params)] + [p.mass_matrix(params) for p in self.panels]
        return jax.scipy.linalg.block_diag(*blocks)

    def mass_product(self, a, params: Params) -> Float[Array, " n"]:
        """``M a`` block by block (hub, then the identical panels as one batched product), equal to
        ``mass_matrix(params) @ a`` and a fraction of its cost."""
        panel = self.panels[0].mass_matrix(params)
        hub = jnp.sum(NCFHub.mass_matrix(params) * a[None, :NCFHub.n_coords], axis=1)  # 4 x 4: no GEMM call
        parts = [hub, (self._stacked(a) @ panel.T).reshape(-1)]
        return jnp.concatenate(parts)

    # ---- kinematics ---------------------------------------------------------------------
    def hinge_frames(self, q: Array, params: Params) -> tuple:
        """Per hinge: (bearing point, parent direction, journal point, child root direction)."""
        q_hub = q[:4]
        parent_point = NCFHub.point(q_hub, self.bearing_local(params), params)
        parent_dir = NCFHub.axis(q_hub)
        frames = []
        for k, panel in enumerate(self.panels):
            qk = self.panel_coords(q, k)
            root, root_dir = panel.root(qk)
            frames.append((parent_point, parent_dir, root, root_dir))
            parent_point, parent_dir = panel.tip(qk)
        return frames

    def _relative_angle(self, k: int, parent_dir, child_dir, params: Params):
        """Deployment angle of hinge k, 0 folded, positive in the deployment sense, measured
        about a reference halfway to the lock angle so it is continuous over (-pi, pi) around it."""
        sign = self.hinge_sign(k)
        mid = 0.5 * jnp.asarray(params.lock_angle)[k]
        ref = rotate(parent_dir, self.fold_angle(k) + sign * mid)
        return mid + sign * angle_between(ref, child_dir)

    def hinge_angles(self, q, params: Params) -> Float[Array, " h"]:
        """theta_i from the end slopes (ANCF) or body axes (rigid) [rad] (MODEL.md §3)."""
        frames = self.hinge_frames(q, params)
        return jnp.stack([self._relative_angle(k, f[1], f[3], params) for k, f in enumerate(frames)])

    def chord_angles(self, q, params: Params) -> Float[Array, " h"]:
        """psi_i: as theta_i but with each panel's root-to-tip chord (MODEL.md §4) [rad]."""
        parent = NCFHub.axis(q[:4])
        out = []
        for k, panel in enumerate(self.panels):
            qk = self.panel_coords(q, k)
            chord = panel.tip(qk)[0] - panel.root(qk)[0]
            out.append(self._relative_angle(k, parent, chord, params))
            parent = chord
        return jnp.stack(out)

    @staticmethod
    def hub_angle(q) -> Float[Array, ""]:
        """Hub attitude phi [rad]."""
        return direction_angle(NCFHub.axis(q[:4]))

    def interface(self, q, params: Params) -> Float[Array, " r"]:
        """Interface coordinates s(q): [e_k, R_J alpha_J,k - R_B alpha_B,k]* (clearance), theta, phi."""
        frames = self.hinge_frames(q, params)
        parts = []
        if self.clearance:
            for bearing, parent_dir, journal, child_dir in frames:
                parts.append(journal - bearing)
                parts.append(slip_rate(direction_angle(child_dir), direction_angle(parent_dir), params)[None])
        parts.append(self.hinge_angles(q, params))
        parts.append(self.hub_angle(q)[None])
        return jnp.concatenate(parts)

    def constraints(self, q, params: Params) -> Float[Array, " m"]:
        """Phi(q): hub rigidity, rigid-panel rigidity, and pinned joints when ideal."""
        parts = [NCFHub.constraints(q[:4], params)]
        parts += [p.constraints(self.panel_coords(q, k), params) for k, p in enumerate(self.panels)]
        if not self.clearance:
            for bearing, _, journal, _ in self.hinge_frames(q, params):
                parts.append(ideal_joint_constraint(journal, bearing))
        return jnp.concatenate(parts)

    # ---- forces -------------------------------------------------------------------------
    def _split(self, s):
        nc, h = self.n_clearance, self.n_hinges
        nj = JOINT_COORDS * nc
        return s[:nj].reshape(nc, JOINT_COORDS), s[nj: nj + h], s[-1]

    def eccentricities(self, q, params: Params) -> Float[Array, "j 2"]:
        """Eccentricity ``e = r_J - r_B`` of each clearance joint [m], shape (n_clearance, 2)."""
        return self._split(self.interface(q, params))[0][:, :2]

    def _joint_force(self, x, x_dot, approach_speed, params: Params):
        """One clearance joint in its interface coordinates x = (e, slip): (generalized force
        (F_x, F_y, F_T), normal force)."""
        c = slip_force(x[:2], x_dot[:2], x_dot[2], approach_speed, params)
        return self._joint_vector(c), c.normal

    @staticmethod
    def _joint_vector(c) -> Float[Array, "3"]:
        """A joint's generalized force conjugate to (e, slip): (F_x, F_y, F_T)."""
        return jnp.concatenate([c.force, c.tangential[None]])

    def _hinge_torques(self, theta, theta_dot, state: MechanismState, params: Params, design: Design):
        """(total torque on each hinge angle, latch torque, cable-loop torque) [N m]."""
        lock = latch_torque(theta, theta_dot, state.engaged, params, state.hooked)
        tau_ccl, loop = ccl_torques(theta, theta_dot, params, cables=self.cables)
        return spring_torque(theta, design, params) + lock + tau_ccl, lock, loop

    def mechanism_forces(self, s, s_dot, state: MechanismState, params: Params,
                         design: Design) -> MechanismOutput:
        """Generalized forces conjugate to s (N on e, N m on angles) and recorded quantities."""
        joints, theta, phi = self._split(s)
        joints_dot, theta_dot, phi_dot = self._split(s_dot)
        fj, normals = jax.vmap(self._joint_force, (0, 0, 0, None))(
            joints, joints_dot, state.approach_speed, params)
        tau, lock, loop = self._hinge_torques(theta, theta_dot, state, params, design)
        f = self._stack_forces(fj, tau, phi, phi_dot, params)
        return MechanismOutput(f=f, contact_normal=normals, lock_torque=lock, ccl_torque=loop)

    def _joint_blocks(self, joints, joints_dot, state: MechanismState, params: Params):
        """Per clearance joint: (df/dx (j, 3, 3), df/dx_dot (j, 3, 3), f (j, 3)) from the closed-form
        Jacobian of :func:`~jaxarray.joints.clearance_force_jacobian`; the slip coordinate enters the force
        only through its rate, so its column of df/dx is zero."""
        def one(x, x_dot, approach):
            c, jac = clearance_force_jacobian(x[:2], x_dot[:2], x_dot[2], approach, params)
            return jnp.concatenate([jac[:, :2], jnp.zeros((3, 1))], axis=1), jac[:, 2:], self._joint_vector(c)
        return jax.vmap(one)(joints, joints_dot, state.approach_speed)

    @staticmethod
    def _stack_forces(fj, tau, phi, phi_dot, params: Params):
        return jnp.concatenate([fj.reshape(-1), tau, attitude_torque(phi, phi_dot, params)[None]])

    def mechanism_jacobians(self, s, s_dot, state: MechanismState, params: Params, design: Design):
        """(f, df/ds, df/ds_dot): each block depends only on its own interface coordinates, so the
        Jacobians are block-diagonal and formed block by block (3 x 3 per joint, h x h, 1 x 1): the
        fast blocks of :meth:`joint_jacobians` and the hub controller's."""
        f, fs, fsd = self.joint_jacobians(s, s_dot, state, params, design)
        kp = -jnp.asarray(params.attitude_kp).reshape(1, 1)
        kd = -jnp.asarray(params.attitude_kd).reshape(1, 1)
        block = jax.scipy.linalg.block_diag
        return f, block(fs, kp), block(fsd, kd)

    def joint_jacobians(self, s, s_dot, state: MechanismState, params: Params, design: Design):
        """(f, df/ds, df/ds_dot) with the Jacobians of the first :attr:`n_fast` coordinates only
        (clearance joints and hinge angles): what each Newton iteration needs."""
        joints, theta, phi = self._split(s)
        joints_dot, theta_dot, phi_dot = self._split(s_dot)
        jx, jxd, fj = self._joint_blocks(joints, joints_dot, state, params)
        hf = lambda th, thd: (self._hinge_torques(th, thd, state, params, design)[0],) * 2  # noqa: E731
        (ht, htd), tau = jax.jacfwd(hf, argnums=(0, 1), has_aux=True)(theta, theta_dot)
        f = self._stack_forces(fj, tau, phi, phi_dot, params)
        block = jax.scipy.linalg.block_diag
        return f, block(*jx, ht), block(*jxd, htd)

    def _stacked(self, x) -> Array:
        """The panels' coordinates as rows ``(n_panels, panel.n_coords)`` (the panels are identical, so
        their forces are one vmapped evaluation, not one set of kernels per panel)."""
        return jnp.stack([self.panel_coords(x, k) for k in range(len(self.panels))])

    def internal_force(self, q, v, params: Params) -> Float[Array, " n"]:
        panel = self.panels[0]
        f = jax.vmap(lambda qk, vk: panel.internal_force(qk, vk, params))(self._stacked(q), self._stacked(v))
        return jnp.concatenate([jnp.zeros(NCFHub.n_coords), f.reshape(-1)])

    def internal_jacobians(self, q, v, params: Params) -> tuple[Array, Array]:
        """Block-diagonal (K, C) of the bodies' internal forces."""
        panel = self.panels[0]
        ks, cs = jax.vmap(lambda qk, vk: panel.internal_jacobians(qk, vk, params))(self._stacked(q), self._stacked(v))
        zero = jnp.zeros((NCFHub.n_coords, NCFHub.n_coords))
        block = jax.scipy.linalg.block_diag
        return block(zero, *ks), block(zero, *cs)

    def mechanism_output(self, q, v, state: MechanismState, params: Params, design: Design):
        """Mechanism forces and recorded quantities at (q, v)."""
        s, s_dot = jax.jvp(lambda x: self.interface(x, params), (q,), (v,))
        return self.mechanism_forces(s, s_dot, state, params, design)

    # ---- states and energy --------------------------------------------------------------
    def initial_mechanism_state(self, params: Params) -> MechanismState:
        h = self.n_hinges
        return MechanismState(
            engaged=jnp.zeros(h, bool),
            hooked=jnp.zeros(h, bool),
            dwell=jnp.zeros(h),
            latch_time=jnp.full(h, jnp.nan),
            approach_speed=jnp.full(self.n_clearance, params.impact_velocity_floor),
        )

    def update_mechanism_state(self, state: MechanismState, q, v, t, params: Params,
                               dt: float = 0.0) -> MechanismState:
        """After a converged step of length ``dt`` ending at ``t``: stop contact and pin engagement
        (both persistent) and the impact-velocity memory."""
        theta = self.hinge_angles(q, params)
        lock = jnp.asarray(params.lock_angle)
        engaged = state.engaged | (theta >= lock)
        past = theta >= lock + params.latch_overtravel
        dwell = jnp.where(past, state.dwell + dt, 0.0)
        hooked = state.hooked | (past & (dwell >= params.latch_dwell - 0.5 * dt))  # to within half a step
        latch_time = jnp.where(hooked & ~state.hooked, t, state.latch_time)
        s, s_dot = jax.jvp(lambda x: self.interface(x, params), (q,), (v,))
        joints, _, _ = self._split(s)
        joints_dot, _, _ = self._split(s_dot)
        speeds = [update_impact_velocity(joints[k, :2], joints_dot[k, :2], state.approach_speed[k], params)
                  for k in range(self.n_clearance)]
        approach = jnp.stack(speeds) if speeds else state.approach_speed
        return MechanismState(engaged=engaged, hooked=hooked, dwell=dwell, latch_time=latch_time,
                              approach_speed=approach)

    def energy(self, q, v, state: MechanismState, params: Params, design: Design) -> Float[Array, ""]:
        """Total mechanical energy [J]: kinetic, strain, springs, cable loop, latches, contact,
        and the controller's proportional term ``K_p phi^2 / 2``."""
        kinetic = 0.5 * v @ self.mass_matrix(params) @ v
        strain = sum(p.elastic_energy(self.panel_coords(q, k), params) for k, p in enumerate(self.panels))
        theta = self.hinge_angles(q, params)
        potential = (spring_potential(theta, design, params) + ccl_potential(theta, params, self.cables)
                     + latch_potential(theta, state.engaged, params, state.hooked)
                     + attitude_potential(self.hub_angle(q), params))
        if self.clearance:
            for bearing, _, journal, _ in self.hinge_frames(q, params):
                potential = potential + contact_potential(journal - bearing, params)
        return kinetic + strain + potential

    def body_angular_momenta(self, q, v, params: Params) -> Float[Array, " b"]:
        """Each body's angular momentum about the origin [kg m^2/s] (hub first, then the panels),
        ``L_b = (d q_b / d alpha)^T M_b v_b`` (Noether): a rotation alpha of the whole array turns every coordinate
        pair (the NCF points, the ANCF nodes' positions and slopes) as a 2-vector, so ``d q / d alpha`` is each pair
        turned by 90 degrees. For an NCF body whose point i is its centre of mass this is ``m r_i x v_i + I omega``."""
        turned = (q.reshape(-1, 2) @ R90.T).reshape(-1)
        terms = turned * self.mass_product(v, params)  # M is block diagonal: body b's terms are its own slice
        bounds = (0, *self.offsets)
        return jnp.stack([jnp.sum(terms[a:b]) for a, b in zip(bounds[:-1], bounds[1:], strict=True)])

    def angular_momentum(self, q, v, params: Params) -> Float[Array, ""]:
        """Total angular momentum about the origin [kg m^2/s] (the sum of :meth:`body_angular_momenta`). Every force
        between the bodies (joints, springs, cable loop, latches) is internal, so with the attitude controller off
        (``attitude_kp = attitude_kd = 0``) L is conserved; with clearance joints up to the friction's moment
        ``(|e| - c) F_T`` about the two pin centres together, zero without friction."""
        return jnp.sum(self.body_angular_momenta(q, v, params))


__all__ = ["ArraySystem", "MechanismOutput", "MechanismState"]
