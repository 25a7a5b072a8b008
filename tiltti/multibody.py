"""Kinematic chains of rigid links and the generalized inertial forces of bodies riding on them.

The coupled tiltrotor (docs/coupled_model_design.md) is a chain: wing tip -> pylon -> gimbal ->
rotor azimuth -> blade root (precone, pitch). Each link moves relative to its parent by a fixed
offset and rotation followed by one joint motion (a rotation about, or a translation along, a
fixed axis) whose coordinate is a function of the chain's generalized coordinates ``q`` plus a
prescribed function of time. Propagating velocities and accelerations link by link (the usual
recursive rigid-body kinematics) gives, in the components of every link frame,

    omega = W q_dot + omega_0,          v_O = V q_dot + v_0                                   (1)
    alpha = W q_ddot + alpha_c,         a_O = V q_ddot + a_c                                  (2)

where ``V`` and ``W`` are the partial velocities (3 x n) and ``alpha_c``, ``a_c`` collect the
velocity-product and prescribed terms. A body carried by a link frame with inertial resultant
``F = int a dm`` and moment ``M_O = int r x a dm`` about the frame origin (frame components)
contributes the generalized inertial force

    f = V^T F + W^T M_O                                                                       (3)

to the chain coordinates: Kane's form of ``d/dt dT/dq_dot - dT/dq`` (Lagrange's equations of the
second kind; Kane & Levinson 1985, ch. 4). A flexible beam in a link frame takes ``(omega, alpha,
a_O)`` as the :class:`tiltti.beam.FrameMotion` of its elements, so the same frame feeds both.

Everything here is a numpy reference (one configuration at a time) with exact derivatives; the
tests check ``V``, ``W`` and the accelerations against complex-step and finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol, Sequence

import numpy as np



def skew(vector: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[w]`` with ``[w] r = w x r``, keeping the dtype (complex step)."""
    w = np.asarray(vector)
    return np.array([[0.0 * w[0], -w[2], w[1]], [w[2], 0.0 * w[0], -w[0]], [-w[1], w[0], 0.0 * w[0]]])


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of a right-hand rotation by ``angle`` about the unit ``axis`` (Rodrigues).

    Works for complex ``angle`` as well (complex-step derivatives in the tests).
    """
    axis = np.asarray(axis, dtype=float)
    k = skew(axis)
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


class JointCoordinate(Protocol):
    """The part of a joint coordinate that depends on the chain coordinates ``q``."""

    def value(self, q: np.ndarray) -> float: ...

    def gradient(self, q: np.ndarray) -> np.ndarray: ...

    def hessian(self, q: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class LinearCoordinate:
    """Joint coordinate ``sum_j weights[j] q[indices[j]]`` (a plain DOF: one index, weight 1)."""

    indices: tuple[int, ...]
    weights: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        if len(self.indices) != len(self.weights):
            raise ValueError(
                f"LinearCoordinate: {len(self.indices)} indices but {len(self.weights)} weights"
            )

    def value(self, q: np.ndarray) -> float:
        return sum(w * q[i] for i, w in zip(self.indices, self.weights))

    def gradient(self, q: np.ndarray) -> np.ndarray:
        g = np.zeros(q.shape[0], dtype=q.dtype)
        for i, w in zip(self.indices, self.weights):
            g[i] += w
        return g

    def hessian(self, q: np.ndarray) -> np.ndarray:
        return np.zeros((q.shape[0], q.shape[0]), dtype=q.dtype)


@dataclass(frozen=True)
class Joint:
    """One link of a chain, relative to its parent link.

    The link frame is reached from the parent frame by the fixed ``offset`` (parent components),
    the fixed rotation ``orientation`` (columns: the link's fixed axes in parent components), then
    the joint motion of coordinate ``s = coordinate(q) + prescribed(t)``: a rotation by ``s`` about
    ``axis`` or a translation by ``s`` along ``axis`` (``axis`` in the components of the frame
    after ``orientation``).

    Attributes
    ----------
    kind:
        ``"rotation"``, ``"translation"``, or ``"fixed"`` (no motion).
    axis:
        Unit vector of the joint.
    offset:
        Fixed translation from the parent origin, m.
    orientation:
        Fixed rotation (3 x 3, orthonormal).
    coordinate:
        Dependence of the joint coordinate on ``q`` (``None``: none).
    """

    kind: Literal["rotation", "translation", "fixed"] = "fixed"
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.eye(3))
    coordinate: JointCoordinate | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("rotation", "translation", "fixed"):
            raise ValueError(f"Joint.kind = {self.kind!r}: must be 'rotation', 'translation' or 'fixed'")
        axis = np.asarray(self.axis, dtype=float)
        if axis.shape != (3,) or abs(np.linalg.norm(axis) - 1.0) > 1e-12:
            raise ValueError(f"Joint.axis = {axis.tolist()}: must be a unit 3-vector")
        orientation = np.asarray(self.orientation, dtype=float)
        if orientation.shape != (3, 3) or not np.allclose(orientation.T @ orientation, np.eye(3),
                                                          atol=1e-12):
            raise ValueError("Joint.orientation: must be an orthonormal 3 x 3 matrix")
        offset = np.asarray(self.offset, dtype=float)
        if offset.shape != (3,):
            raise ValueError(f"Joint.offset: shape {offset.shape} must be (3,)")
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "orientation", orientation)
        object.__setattr__(self, "offset", offset)


@dataclass(frozen=True)
class Prescribed:
    """Prescribed part of one joint coordinate at the current time: value, rate, acceleration."""

    value: float = 0.0
    rate: float = 0.0
    acceleration: float = 0.0


@dataclass(frozen=True)
class LinkMotion:
    """Pose and motion of one link frame (vectors in the link frame's own components).

    Attributes
    ----------
    rotation:
        Link axes in inertial components (3 x 3).
    position:
        Origin in inertial components (3,).
    angular_velocity, angular_acceleration, origin_velocity, origin_acceleration:
        ``omega``, ``alpha``, ``v_O``, ``a_O`` of eqs. (1)–(2).
    angular_partial, velocity_partial:
        ``W`` and ``V`` (3 x n).
    """

    rotation: np.ndarray
    position: np.ndarray
    angular_velocity: np.ndarray
    angular_acceleration: np.ndarray
    origin_velocity: np.ndarray
    origin_acceleration: np.ndarray
    angular_partial: np.ndarray
    velocity_partial: np.ndarray


def chain_motion(
    joints: Sequence[Joint],
    q: np.ndarray,
    q_dot: np.ndarray,
    q_ddot: np.ndarray,
    prescribed: Sequence[Prescribed] | None = None,
    base: LinkMotion | None = None,
) -> list[LinkMotion]:
    """Motion of every link of a chain by forward recursion of velocities and accelerations.

    Parameters
    ----------
    joints:
        The links in order from the base.
    q, q_dot, q_ddot:
        Chain coordinates and their rates (n,). Complex values are allowed (complex step).
    prescribed:
        Prescribed part of each joint coordinate (default zero).
    base:
        Motion of the frame the first joint hangs from (default: the inertial frame at rest).

    Returns
    -------
    list of LinkMotion, one per joint.

    Notes
    -----
    For a rotation joint with ``R = orientation @ Rot(axis, s)`` and parent quantities
    ``(omega_p, alpha_p, v_p, a_p)``::

        omega = R^T omega_p + e s_dot
        alpha = R^T alpha_p + e s_ddot + (R^T omega_p) x e s_dot
        v     = R^T (v_p + omega_p x d)
        a     = R^T (a_p + alpha_p x d + omega_p x (omega_p x d))

    and for a translation joint, with ``r = d + orientation e s`` and ``R = orientation``::

        v = R^T (v_p + omega_p x r) + e s_dot
        a = R^T (a_p + alpha_p x r + omega_p x (omega_p x r) + 2 omega_p x R e s_dot) + e s_ddot

    where ``s_dot = g.q_dot + prescribed rate`` and ``s_ddot = g.q_ddot + q_dot^T H q_dot +
    prescribed acceleration``.
    """
    q = np.asarray(q)
    n = q.shape[0]
    dtype = np.result_type(q, q_dot, q_ddot, float)
    prescribed = list(prescribed) if prescribed is not None else [Prescribed()] * len(joints)
    if len(prescribed) != len(joints):
        raise ValueError(f"prescribed: {len(prescribed)} entries for {len(joints)} joints")
    if base is None:
        zero = np.zeros(3, dtype=dtype)
        base = LinkMotion(np.eye(3, dtype=dtype), zero, zero, zero, zero, zero,
                          np.zeros((3, n), dtype=dtype), np.zeros((3, n), dtype=dtype))
    parent = base
    out: list[LinkMotion] = []
    for joint, given in zip(joints, prescribed):
        if joint.coordinate is not None:
            grad = joint.coordinate.gradient(q)
            s = joint.coordinate.value(q) + given.value
            s_dot = grad @ q_dot + given.rate
            s_ddot = grad @ q_ddot + q_dot @ joint.coordinate.hessian(q) @ q_dot + given.acceleration
        else:
            grad = np.zeros(n, dtype=dtype)
            s, s_dot, s_ddot = given.value, given.rate, given.acceleration
        w_p, al_p = parent.angular_velocity, parent.angular_acceleration
        v_p, a_p = parent.origin_velocity, parent.origin_acceleration
        W_p, V_p = parent.angular_partial, parent.velocity_partial
        e = joint.axis
        if joint.kind == "rotation":
            rel = joint.orientation @ rotation_about(e, s)
            arm = joint.offset
        else:
            rel = joint.orientation
            arm = joint.offset + (joint.orientation @ e) * (s if joint.kind == "translation" else 0.0)
        rt = rel.T
        omega = rt @ w_p
        alpha = rt @ al_p
        v = rt @ (v_p + np.cross(w_p, arm))
        a = rt @ (a_p + np.cross(al_p, arm) + np.cross(w_p, np.cross(w_p, arm)))
        W = rt @ W_p
        V = rt @ (V_p - skew(arm) @ W_p)
        if joint.kind == "rotation":
            alpha = alpha + e * s_ddot + np.cross(omega, e) * s_dot
            omega = omega + e * s_dot
            W = W + np.outer(e, grad)
        elif joint.kind == "translation":
            a = a + rt @ (2.0 * np.cross(w_p, joint.orientation @ e) * s_dot) + e * s_ddot
            v = v + e * s_dot
            V = V + np.outer(e, grad)
        motion = LinkMotion(
            rotation=parent.rotation @ rel,
            position=parent.position + parent.rotation @ arm,
            angular_velocity=omega,
            angular_acceleration=alpha,
            origin_velocity=v,
            origin_acceleration=a,
            angular_partial=W,
            velocity_partial=V,
        )
        out.append(motion)
        parent = motion
    return out


@dataclass(frozen=True)
class RigidInertia:
    """Mass properties of a rigid body in the components of the link frame that carries it.

    Attributes
    ----------
    mass:
        kg, > 0.
    cg:
        Centre of mass relative to the frame origin, m.
    inertia:
        Inertia tensor about the centre of mass (3 x 3), kg m^2.
    """

    mass: float
    cg: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"RigidInertia.mass = {self.mass}: must be finite and > 0")
        object.__setattr__(self, "cg", np.asarray(self.cg, dtype=float))
        object.__setattr__(self, "inertia", np.asarray(self.inertia, dtype=float))

    def spatial_inertia(self) -> np.ndarray:
        """6 x 6 inertia about the frame origin mapping ``(a_O, alpha)`` to ``(F, M_O)``.

        ``F = m a_O - m [c] alpha``, ``M_O = m [c] a_O + J_O alpha`` with
        ``J_O = I_c + m (|c|^2 1 - c c^T)`` (parallel-axis theorem).
        """
        m, c = self.mass, self.cg
        jo = self.inertia + m * (c @ c * np.eye(3) - np.outer(c, c))
        out = np.zeros((6, 6))
        out[:3, :3] = m * np.eye(3)
        out[:3, 3:] = -m * skew(c)
        out[3:, :3] = m * skew(c)
        out[3:, 3:] = jo
        return out


def rigid_body_resultants(body: RigidInertia, motion: LinkMotion) -> tuple[np.ndarray, np.ndarray]:
    """Inertial resultant ``F = int a dm`` and moment ``M_O = int r x a dm`` (frame components).

    ``F = m (a_O + alpha x c + omega x (omega x c))``,
    ``M_O = m c x a_O + J_O alpha + omega x J_O omega``.
    """
    m, c = body.mass, body.cg
    w, al, a0 = motion.angular_velocity, motion.angular_acceleration, motion.origin_acceleration
    jo = body.spatial_inertia()[3:, 3:]
    force = m * (a0 + np.cross(al, c) + np.cross(w, np.cross(w, c)))
    moment = m * np.cross(c, a0) + jo @ al + np.cross(w, jo @ w)
    return force, moment


def generalized_force(motion: LinkMotion, force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """Eq. (3): ``V^T F + W^T M_O`` on the chain coordinates."""
    return motion.velocity_partial.T @ force + motion.angular_partial.T @ moment


def rigid_body_mass_matrix(body: RigidInertia, motion: LinkMotion) -> np.ndarray:
    """``d f / d q_ddot = [V; W]^T S [V; W]`` for a rigid body (S its spatial inertia)."""
    partial = np.vstack([motion.velocity_partial, motion.angular_partial])
    return partial.T @ body.spatial_inertia() @ partial


def rigid_body_kinetic_energy(body: RigidInertia, motion: LinkMotion) -> float:
    """``T = m |v_c|^2 / 2 + omega . I_c omega / 2`` with ``v_c = v_O + omega x c``."""
    w = motion.angular_velocity
    vc = motion.origin_velocity + np.cross(w, body.cg)
    return 0.5 * body.mass * vc @ vc + 0.5 * w @ body.inertia @ w
