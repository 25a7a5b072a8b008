"""The coupled structural residual on the Taichi kernel :mod:`tiltti.kernels.coupled`, batched.

:class:`CoupledBatch` packs B coupled models (each with its controls, optionally a
:class:`tiltti.coupled.SwashplateExcitation`) into the kernel's arrays once; :meth:`CoupledBatch.
structural_residual` then evaluates ``R(q, q_dot, q_ddot, t)`` of every case in one launch. The
numpy reference is :func:`tiltti.coupled.structural_residual`; the kinematic chain is packed from
the reference's own :func:`tiltti.coupled.hub_chain` and :func:`tiltti.coupled.blade_joints`
joint lists, so both evaluate the same chain. Cases may differ in every parameter, mesh
(element counts too), gimbal locking and drive mode; they share the number of blades and the
Gauss rule. Aerodynamics are not part of this kernel yet.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from tiltti.beam import (
    NODE_DOF_TO_KINEMATIC,
    BeamMesh,
    N_ELEMENT_DOFS,
    SECTION_FIELDS,
    node_dofs,
    reference_shape_table,
)
from tiltti.coupled import (
    CONTROL_NAMES,
    Controls,
    CoupledModel,
    CoupledStructure,
    PitchCoordinate,
    blade_joints,
    hub_chain,
)
from tiltti.multibody import Joint, LinearCoordinate, RigidInertia

_KINDS = {"fixed": 0, "rotation": 1, "translation": 2, "tilt": 3}


def _structure_of(model) -> CoupledStructure:
    return model.structure if isinstance(model, CoupledModel) else model


def _linear_columns(coordinate, where: str) -> list[float]:
    """``[parent index, weight, offset, rate]`` of a single-index (or prescribed) LinearCoordinate."""
    if not isinstance(coordinate, LinearCoordinate) or len(coordinate.indices) > 1:
        raise ValueError(f"{where}: the kernel takes LinearCoordinate joints of at most one "
                         f"coordinate (or the pitch coordinate), got {coordinate!r}")
    index = coordinate.indices[0] if coordinate.indices else -1
    weight = coordinate.weights[0] if coordinate.indices else 0.0
    return [float(index), float(weight), float(coordinate.offset), float(coordinate.rate)]


def _joint_row(joint: Joint, base: int, action: int, blade: int, where: str) -> np.ndarray:
    """One row of the kernel's joint table (columns ``J_*`` of :mod:`tiltti.kernels.coupled`)."""
    from tiltti.kernels import coupled as kc

    row = np.zeros(kc.N_JOINT)
    row[kc.J_KIND] = _KINDS[joint.kind]
    row[kc.J_BASE] = base
    row[kc.J_ACTION] = action
    row[kc.J_BLADE] = blade
    row[kc.J_COORD] = -1.0
    row[kc.J_COORD2] = -1.0
    row[kc.J_AXIS:kc.J_AXIS + 3] = joint.axis
    row[kc.J_OFFSET:kc.J_OFFSET + 3] = joint.offset
    row[kc.J_ORIENTATION:kc.J_ORIENTATION + 9] = joint.orientation.reshape(-1)
    if joint.kind in ("rotation", "translation"):
        if isinstance(joint.coordinate, PitchCoordinate):
            if joint.coordinate.blade != blade:
                raise ValueError(f"{where}: pitch coordinate of blade {joint.coordinate.blade}")
            row[kc.J_COORD_KIND] = kc.COORD_PITCH
        else:
            row[kc.J_COORD_KIND] = kc.COORD_LINEAR
            row[kc.J_COORD:kc.J_COORD + 4] = _linear_columns(joint.coordinate, where)
    elif joint.kind == "tilt":
        row[kc.J_AXIS:kc.J_AXIS + 3] = joint.tilt_axes[0]
        row[kc.J_AXIS2:kc.J_AXIS2 + 3] = joint.tilt_axes[1]
        row[kc.J_COORD:kc.J_COORD + 4] = _linear_columns(joint.tilt_coordinates[0], where)
        row[kc.J_COORD2:kc.J_COORD2 + 4] = _linear_columns(joint.tilt_coordinates[1], where)
    return row


def _joint_table(structure: CoupledStructure, controls: Controls) -> tuple[np.ndarray, PitchCoordinate]:
    """Joint rows of the whole chain in kernel order: tip to pylon, pylon to hub, drive, blades."""
    from tiltti.kernels import coupled as kc

    chains = hub_chain(structure)
    rows = []
    segments = [(chains["tip_to_pylon"], kc.BASE_PREVIOUS, kc.ACTION_PYLON, 0),
                (chains["pylon_to_spin"], kc.BASE_PYLON, kc.ACTION_HUB, 0),
                (chains["drive"], kc.BASE_PYLON, kc.ACTION_DRIVE, 0)]
    pitches = []
    for k in range(structure.blades):
        joints = blade_joints(structure, k, controls)
        pitches += [j.coordinate for j in joints if isinstance(j.coordinate, PitchCoordinate)]
        segments.append((joints, kc.BASE_SPIN, kc.ACTION_BLADE, k))
    for joints, base, action, blade in segments:
        for i, joint in enumerate(joints):
            rows.append(_joint_row(joint, base if i == 0 else kc.BASE_PREVIOUS,
                                   action if i == len(joints) - 1 else kc.ACTION_NONE, blade,
                                   f"joint {i} of segment ending in action {action}"))
    if len(pitches) != structure.blades:
        raise ValueError(f"blade_joints: {len(pitches)} pitch joints for {structure.blades} blades")
    return np.stack(rows), pitches[0]


def _params(structure: CoupledStructure, controls: Controls, pitch: PitchCoordinate) -> np.ndarray:
    from tiltti.kernels import coupled as kc

    out = np.zeros(kc.N_PARAMS)
    out[kc.P_TAN_DELTA3] = pitch.pitch_flap
    out[kc.P_FREEWHEELING] = 1.0 if pitch.freewheeling else 0.0
    out[kc.P_ROTOR_SPEED] = pitch.rotor_speed
    out[kc.P_AZIMUTH0] = pitch.azimuth0
    out[kc.P_BLADES] = pitch.blades
    out[kc.P_GIMBAL_STIFFNESS] = structure.gimbal_stiffness
    out[kc.P_GIMBAL_DAMPING] = structure.gimbal_damping
    out[kc.P_CONTROLS:kc.P_CONTROLS + 3] = [controls.collective, controls.cyclic_cos, controls.cyclic_sin]
    out[kc.P_EXCITATION] = -1.0
    excitation = controls.excitation
    if excitation is not None:
        out[kc.P_EXCITATION:kc.P_EXCITATION + 5] = [
            CONTROL_NAMES.index(excitation.control), excitation.amplitude_rad,
            excitation.frequency_hz, excitation.start_s, excitation.cycles]
    return out


def _rigid_row(body: RigidInertia) -> np.ndarray:
    return np.concatenate([[body.mass], body.cg, np.asarray(body.inertia, dtype=float).reshape(-1)])


def _node_body_rows(mesh: BeamMesh, beam: int) -> list[np.ndarray]:
    nodes = mesh.node_positions()
    rows = []
    for node, body in mesh.bodies:
        dofs = node_dofs(node, mesh.n_elements, mesh.cantilever)[NODE_DOF_TO_KINEMATIC]
        rows.append(np.concatenate([[beam, nodes[node]], dofs.astype(float),
                                    body.mass_moments().reshape(-1)]))
    return rows


@dataclass(frozen=True)
class CoupledBatch:
    """B coupled structures packed for :func:`tiltti.kernels.coupled.coupled_residual_kernel`.

    Build with :meth:`pack`. ``n_dofs[b]`` is each case's DOF count; state and residual arrays
    are ``[B, max(n_dofs)]``, zero past each case's own count.
    """

    n_dofs: np.ndarray
    arrays: dict

    @classmethod
    def pack(cls, models: Sequence, controls: Sequence[Controls]) -> CoupledBatch:
        """Pack ``models`` (:class:`tiltti.coupled.CoupledModel` or ``CoupledStructure``) and one
        :class:`tiltti.coupled.Controls` per model (the excitation is evaluated in the kernel)."""
        from tiltti.kernels import coupled as kc

        structures = [_structure_of(m) for m in models]
        if len(structures) != len(controls) or not structures:
            raise ValueError(f"CoupledBatch.pack: {len(structures)} models and {len(controls)} "
                             "controls; need the same number, at least 1")
        first = structures[0]
        rule = first.wing_mesh.rule
        for i, s in enumerate(structures):
            if s.blades != first.blades:
                raise ValueError(f"CoupledBatch.pack: model {i} has {s.blades} blades, model 0 "
                                 f"{first.blades}; a batch shares the blade count")
            for name in ("wing_mesh", "blade_mesh"):
                mesh = getattr(s, name)
                if not np.array_equal(mesh.rule.points, rule.points):
                    raise ValueError(f"CoupledBatch.pack: model {i} {name} Gauss rule differs from "
                                     "model 0's wing rule; a batch shares one rule")
                if not mesh.cantilever:
                    raise ValueError(f"CoupledBatch.pack: model {i} {name} is not a cantilever")
        n_cases, n_blades = len(structures), first.blades
        layouts = [s.layout for s in structures]
        n_dofs = np.array([lay.n_dofs for lay in layouts])
        n_elements = max(max(s.wing_mesh.n_elements, s.blade_mesh.n_elements) for s in structures)
        n_wing = max(s.wing_mesh.n_dofs for s in structures)
        n_gauss = rule.size
        layout = np.zeros((n_cases, kc.N_PARENT + n_blades + 3), dtype=np.int32)
        params = np.zeros((n_cases, kc.N_PARAMS))
        tables = []
        bodies = np.zeros((n_cases, 3, 13))
        lengths = np.ones((n_cases, 2, n_elements))
        sections = np.zeros((n_cases, 2, n_elements, n_gauss, len(SECTION_FIELDS)))
        wing_damping = np.zeros((n_cases, n_wing, n_wing))
        node_rows = []
        for b, (s, lay, ctrl) in enumerate(zip(structures, layouts, controls)):
            layout[b, :kc.N_PARENT] = lay.parent
            layout[b, kc.N_PARENT:kc.N_PARENT + n_blades] = [sl.start for sl in lay.blades]
            layout[b, kc.N_PARENT + n_blades:] = [s.wing_mesh.n_dofs, s.wing_mesh.n_elements,
                                                  s.blade_mesh.n_elements]
            table, pitch = _joint_table(s, ctrl)
            tables.append(table)
            params[b] = _params(s, ctrl, pitch)
            drive = RigidInertia(mass=0.0, inertia=np.diag([0.0, s.drive_inertia, 0.0]))
            for i, body in enumerate((s.pylon, s.hub, drive)):
                bodies[b, i] = _rigid_row(body)
            for beam, mesh in enumerate((s.wing_mesh, s.blade_mesh)):
                lengths[b, beam, :mesh.n_elements] = mesh.element_lengths
                sections[b, beam, :mesh.n_elements] = mesh.sections.as_array()
            if s.wing_damping is not None:
                wing_damping[b, :s.wing_mesh.n_dofs, :s.wing_mesh.n_dofs] = s.wing_damping
            node_rows.append(_node_body_rows(s.wing_mesh, 0) + _node_body_rows(s.blade_mesh, 1))
        n_node_bodies = max(1, max(len(r) for r in node_rows))
        node_bodies = np.zeros((n_cases, n_node_bodies, kc.NODE_BODY_COLUMNS))
        node_bodies[:, :, 0] = -1.0
        for b, rows in enumerate(node_rows):
            for i, row in enumerate(rows):
                node_bodies[b, i] = row
        longest = max(s.wing_mesh.n_elements for s in structures), max(
            s.blade_mesh.n_elements for s in structures)
        dof_map = np.full((2, n_elements, N_ELEMENT_DOFS), -1, dtype=np.int32)
        for beam, attr in enumerate(("wing_mesh", "blade_mesh")):
            mesh = next(getattr(s, attr) for s in structures
                        if getattr(s, attr).n_elements == longest[beam])
            dof_map[beam, :longest[beam]] = mesh.dof_map  # cantilever maps: a prefix per count
        arrays = dict(
            params=params, layout=layout, joints=np.stack(tables), bodies=bodies, lengths=lengths,
            sections=sections, dof_map=dof_map, node_bodies=node_bodies, wing_damping=wing_damping,
            gauss_points=np.ascontiguousarray(rule.points),
            gauss_weights=np.ascontiguousarray(rule.weights),
            shape_reference=np.ascontiguousarray(reference_shape_table(rule.points)),
        )
        return cls(n_dofs=n_dofs, arrays={k: np.ascontiguousarray(v) for k, v in arrays.items()})

    @property
    def n_cases(self) -> int:
        return int(self.n_dofs.size)

    def structural_residual(self, q, q_dot, q_ddot, time) -> np.ndarray:
        """``R`` of every case, ``[B, max(n_dofs)]`` (zero past each case's count).

        ``q, q_dot, q_ddot``: ``[B, max(n_dofs)]`` (entries past a case's count are ignored);
        ``time``: scalar or ``[B]``.
        """
        from tiltti.kernels.beam import compile_without_advanced_optimization
        from tiltti.kernels.coupled import coupled_residual_kernel
        from tiltti.runtime import ensure_taichi

        ensure_taichi()
        width = int(self.n_dofs.max())
        states = np.zeros((self.n_cases, 3, width))
        for i, v in enumerate((q, q_dot, q_ddot)):
            v = np.asarray(v, dtype=np.float64)
            if v.shape != (self.n_cases, width):
                raise ValueError(f"state {('q', 'q_dot', 'q_ddot')[i]}: shape {v.shape} must be "
                                 f"({self.n_cases}, {width})")
            states[:, i] = v
        for b, n in enumerate(self.n_dofs):
            states[b, :, n:] = 0.0
        times = np.ascontiguousarray(np.broadcast_to(np.asarray(time, dtype=np.float64),
                                                     (self.n_cases,)))
        out = np.empty((self.n_cases, width))
        a = self.arrays
        with compile_without_advanced_optimization():
            coupled_residual_kernel(states, times, a["params"], a["layout"], a["joints"],
                                    a["bodies"], a["lengths"], a["sections"], a["dof_map"],
                                    a["node_bodies"], a["wing_damping"], a["gauss_points"],
                                    a["gauss_weights"], a["shape_reference"], out)
        return out


def structural_residuals(models: Sequence, controls: Sequence[Controls], q, q_dot, q_ddot,
                         time) -> np.ndarray:
    """One-shot :meth:`CoupledBatch.structural_residual` of B models: ``[B, max n]``."""
    return CoupledBatch.pack(models, controls).structural_residual(q, q_dot, q_ddot, time)
