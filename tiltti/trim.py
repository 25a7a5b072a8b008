"""Batched freewheeling trim of a rotor with uniform inflow (rigid blades).

Unknowns per case: collective ``theta_0`` (pitch at 0.75 R), uniform induced velocity ``v`` and,
when the flow is not axial, the cyclic ``theta_1c, theta_1s``. Residuals (each made
dimensionless):

- mean shaft torque ``Q = 0`` (freewheeling), scaled by ``rho pi R^2 (Omega R)^2 R``;
- momentum balance ``T_blade-element(v) - 2 rho A v sqrt(V_e^2 + (V_a + v)^2) = 0``, scaled by
  ``rho pi R^2 (Omega R)^2``;
- non-axial flow only: zero mean hub pitch and roll moments in the nonrotating frame. With the
  gimbal at zero tilt these are the moments that would tilt a free (or spring-restrained) gimbal, so
  they vanish exactly when the first-harmonic gimbal flapping is zero. In pure axial flow every blade
  sees the same steady flow at every azimuth, the hub moments vanish identically and the cyclic is
  zero by symmetry: it is not solved for.

Method: Newton iteration with a forward-difference Jacobian, all cases in one batched evaluation
(``cases x (unknowns + 1)``), steps limited to 0.1 rad and ``0.05 Omega R``; a case is converged
when every scaled residual is below ``tolerance``. Cases that do not converge (for example no
freewheeling state exists: at very low airspeed the profile torque exceeds what the wind can
supply) are flagged, not dropped. ``momentum_valid`` flags solutions outside the range of momentum
theory (windmill state deeper than ``V_a + 2 v >= 0``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tiltti import aero
from tiltti.inflow import momentum_thrust

KNOT = 1852.0 / 3600.0  # m/s


@dataclass(frozen=True)
class TrimResult:
    """Trim per case (SI units, radians).

    Attributes
    ----------
    collective, cyclic_cos, cyclic_sin:
        Blade pitch at 0.75 R and the first-harmonic cyclic.
    induced_velocity:
        Uniform induced velocity (m/s).
    thrust, torque:
        Rotor thrust (N) and shaft torque (N m) at the trim.
    hub_moment:
        ``[case, 3]`` mean hub moment (N m).
    residual:
        ``[case, unknowns]`` scaled residuals at the end.
    converged, momentum_valid:
        Status flags.
    iterations:
        Newton iterations used.
    """

    collective: np.ndarray
    cyclic_cos: np.ndarray
    cyclic_sin: np.ndarray
    induced_velocity: np.ndarray
    thrust: np.ndarray
    torque: np.ndarray
    hub_moment: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    momentum_valid: np.ndarray
    iterations: int


def _evaluate(description, airfoil, stations, omega, airspeed, shaft, unknowns, axial_only, azimuth_count, backend):
    """Scaled residuals ``[case, n]`` and the rotor loads for unknowns ``[case, n]``."""
    collective = unknowns[:, 0]
    induced = unknowns[:, -1]
    cyclic_cos = np.zeros_like(collective) if axial_only else unknowns[:, 1]
    cyclic_sin = np.zeros_like(collective) if axial_only else unknowns[:, 2]
    kinematics = aero.rigid_rotor_kinematics(
        description, stations, omega, airspeed, shaft, induced, collective, cyclic_cos, cyclic_sin,
        azimuth_count=azimuth_count,
    )
    loads = aero.rigid_rotor_loads(description, airfoil, stations, kinematics, omega, section_backend=backend)
    q_scale = aero.torque_scale(description, omega)
    t_scale = q_scale / description.radius
    axial = airspeed * np.cos(shaft)
    edgewise = airspeed * np.sin(shaft)
    momentum = momentum_thrust(induced, axial, edgewise, description.density, description.disk_area)
    columns = [loads.torque / q_scale]
    if not axial_only:
        columns += [loads.hub_moment[:, 0] / q_scale, loads.hub_moment[:, 1] / q_scale]
    columns.append((loads.thrust - momentum) / t_scale)
    return np.stack(columns, -1), loads


def freewheel_trim(
    description: aero.RotorAeroDescription,
    airfoil,
    airspeed,
    rotor_speed=None,
    shaft_angle=0.0,
    stations: aero.BladeStations | None = None,
    backend=None,
    tolerance: float = 1e-12,
    max_iterations: int = 60,
    azimuth_count: int = 4,
    initial_collective=None,
) -> TrimResult:
    """Freewheeling trim of every case (module docstring).

    Parameters
    ----------
    description, airfoil:
        Rotor and its C81 table.
    airspeed, rotor_speed, shaft_angle:
        Per case (broadcast): wind speed (m/s), rotor speed (rad/s, default the description's),
        angle between the shaft and the wind (rad; 0 = axial flow, airplane mode).
    stations:
        Gauss points (default ``aero.blade_stations(description)``).
    backend:
        ``None`` numpy section loads, ``"taichi"`` the Taichi kernel, or a section backend callable.
    tolerance:
        On every scaled residual.
    azimuth_count:
        Azimuth samples per 1/B revolution when the flow is not axial (axial flow uses one).
    initial_collective:
        Start (default: the inflow angle at 0.75 R, ``atan(V_a / (0.75 Omega R))``).
    """
    if backend == "taichi":
        backend = aero.taichi_section_backend
    elif backend == "numpy":
        backend = None
    elif backend is not None and not callable(backend):
        raise ValueError(f"freewheel trim: backend = {backend!r}; allowed: None, 'numpy', 'taichi' or a callable")
    stations = aero.blade_stations(description) if stations is None else stations
    omega0 = description.rotor_speed if rotor_speed is None else rotor_speed
    airspeed, omega, shaft = np.broadcast_arrays(
        *(np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in (airspeed, omega0, shaft_angle))
    )
    if np.any(omega <= 0.0):
        raise ValueError(f"freewheel trim: rotor_speed = {omega[omega <= 0.0][0]!r} rad/s; allowed: > 0")
    n_case = airspeed.size
    axial_only = bool(np.all(shaft == 0.0))
    n_az = 1 if axial_only else azimuth_count
    n_unknown = 2 if axial_only else 4
    tip_speed = omega * description.radius
    x = np.zeros((n_case, n_unknown))
    x[:, 0] = (np.arctan2(airspeed * np.cos(shaft), 0.75 * tip_speed) if initial_collective is None
               else np.broadcast_to(initial_collective, (n_case,)))
    steps = np.zeros(n_unknown)
    steps[:-1] = 1e-7  # rad
    limits = np.full((n_case, n_unknown), 0.1)
    limits[:, -1] = 0.05 * tip_speed
    tile = lambda a: np.repeat(a, n_unknown + 1)  # noqa: E731
    converged = np.zeros(n_case, dtype=bool)
    residual = np.full((n_case, n_unknown), np.inf)
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        step_sizes = np.broadcast_to(steps, (n_case, n_unknown)).copy()
        step_sizes[:, -1] = 1e-7 * tip_speed
        probes = np.repeat(x[:, None, :], n_unknown + 1, axis=1)
        probes[:, 1:, :] += np.eye(n_unknown)[None] * step_sizes[:, None, :]
        values, _ = _evaluate(description, airfoil, stations, tile(omega), tile(airspeed), tile(shaft),
                              probes.reshape(-1, n_unknown), axial_only, n_az, backend)
        values = values.reshape(n_case, n_unknown + 1, n_unknown)
        residual = values[:, 0, :]
        converged = np.all(np.abs(residual) <= tolerance, axis=1)
        if np.all(converged):
            break
        jacobian = (values[:, 1:, :] - values[:, :1, :]).transpose(0, 2, 1) / step_sizes[:, None, :]
        determinant_ok = np.abs(np.linalg.det(jacobian)) > 0.0
        safe_jacobian = np.where(determinant_ok[:, None, None], jacobian, np.eye(n_unknown)[None])
        delta = -np.linalg.solve(safe_jacobian, residual[..., None])[..., 0]
        delta = np.clip(delta, -limits, limits)
        x = np.where((converged | ~determinant_ok)[:, None], x, x + delta)
    residual, loads = _evaluate(description, airfoil, stations, omega, airspeed, shaft, x, axial_only, n_az, backend)
    converged = np.all(np.abs(residual) <= tolerance, axis=1) & np.all(np.isfinite(x), axis=1)
    induced = x[:, -1]
    momentum_valid = (loads.thrust >= 0.0) | (airspeed * np.cos(shaft) + 2.0 * induced >= 0.0)
    zeros = np.zeros(n_case)
    return TrimResult(
        collective=x[:, 0],
        cyclic_cos=zeros if axial_only else x[:, 1],
        cyclic_sin=zeros if axial_only else x[:, 2],
        induced_velocity=induced,
        thrust=loads.thrust,
        torque=loads.torque,
        hub_moment=loads.hub_moment,
        residual=residual,
        converged=converged,
        momentum_valid=momentum_valid,
        iterations=iterations,
    )


def parse_airspeed_range(text: str) -> np.ndarray:
    """``"0:150:10kt"`` -> airspeeds in m/s (start:stop:step, inclusive of stop; units kt or m/s).

    Raises
    ------
    ValueError
        Naming the text and the allowed form.
    """
    allowed = "START:STOP:STEP followed by kt or m/s (e.g. 0:150:10kt), STEP > 0, 0 <= START <= STOP <= 400 kt"
    unit = None
    for suffix, factor in (("kt", KNOT), ("m/s", 1.0)):
        if text.endswith(suffix):
            unit, body = factor, text[: -len(suffix)]
    if unit is None:
        raise ValueError(f"--airspeed {text!r}: no unit; allowed: {allowed}")
    parts = body.split(":")
    try:
        start, stop, step = (float(p) for p in parts) if len(parts) == 3 else (None, None, None)
    except ValueError:
        start = None
    if start is None or step <= 0.0 or not 0.0 <= start <= stop or stop * unit > 400 * KNOT:
        raise ValueError(f"--airspeed {text!r}; allowed: {allowed}")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    return (start + step * np.arange(count)) * unit


# ---------------------------------------------------------------------------------------------
# elastic rotor: trim on the steady deflected blade (axisymmetric, airplane mode, axial flow)


@dataclass(frozen=True)
class ElasticTrimResult:
    """Freewheeling trim on the elastic blade's steady deflected state, per case.

    Attributes
    ----------
    collective, induced_velocity, thrust, torque:
        As :class:`TrimResult` (collective = root pitch added to the pretwist, which is zero at
        0.75 R in the MTR-class blade).
    deflection:
        ``[case, n_dofs]`` steady blade DOFs (``tiltti.beam`` global order) at the trim.
    residual, converged, momentum_valid, iterations:
        As :class:`TrimResult`.
    """

    collective: np.ndarray
    induced_velocity: np.ndarray
    thrust: np.ndarray
    torque: np.ndarray
    deflection: np.ndarray
    residual: np.ndarray
    converged: np.ndarray
    momentum_valid: np.ndarray
    iterations: np.ndarray


@dataclass(frozen=True)
class ElasticBladeAero:
    """Aerodynamic Gauss points on the elements of a blade mesh (covered span only).

    ``xi``, ``weights``: ``[E, G]`` element coordinates and weights (zero outside the aerodynamic
    span); ``pretwist``, ``chord``: ``[E, G]`` from the blade's section table.
    """

    xi: np.ndarray
    weights: np.ndarray
    pretwist: np.ndarray
    chord: np.ndarray


def elastic_blade_aero_points(element_lengths, section_table, aero_start_m: float, gauss_points: int = 3) -> ElasticBladeAero:
    """Gauss points on the part of each element outboard of ``aero_start_m`` (blade station).

    Each element is one aerodynamic panel (the MTR-class blade: four panels between the root
    cutout and the tip, the inboard flexure elements carry no lift); see
    :func:`tiltti.aero.beam_aero_points`.
    """
    nodes = np.concatenate([[0.0], np.cumsum(np.asarray(element_lengths, dtype=np.float64))])
    edges = np.concatenate([[aero_start_m], nodes[nodes > aero_start_m]])
    points = aero.beam_aero_points(element_lengths, edges, gauss_points)
    pretwist = np.interp(points.station, section_table.station_m, section_table.pretwist)
    chord = np.interp(points.station, section_table.station_m, section_table.chord)
    return ElasticBladeAero(points.xi, points.weights, pretwist, chord)


def _elastic_rotor_state(config, mesh_for_pitch, points, airfoil, description, omega, airspeed, collective, induced,
                         q_start, tolerance=1e-11, max_iterations=40):
    """Steady deflection under centrifugal and aerodynamic loads (Newton on
    ``R_struct(q) - Q_aero(q) = 0`` with tangent ``K_struct - dQ_aero/dq``) and the rotor loads."""
    from tiltti.beam import assemble_beam, gather, scatter_matrix, scatter_vector
    from tiltti.structure import blade_frame

    rotor = config.rotor
    precone = np.radians(rotor.precone_deg)
    frame = blade_frame(omega, rotor.hub_radius_m, precone)
    mesh = mesh_for_pitch(collective)
    shaft_axis = np.array([np.sin(precone), 0.0, np.cos(precone)])  # hub Z in blade components
    n_element = mesh.n_elements
    starts = mesh.node_positions()[:-1]
    root = frame.root_position[None, :] + np.stack([starts, 0 * starts, 0 * starts], -1)  # along the blade x
    air = np.broadcast_to(-(airspeed + induced) * shaft_axis, points.xi.shape + (3,))
    dof_map = mesh.dof_map
    q = np.zeros(mesh.n_dofs) if q_start is None else q_start.copy()
    zero = np.zeros((n_element, 15))

    def aero_at(q_global):
        return aero.element_aero_forces(
            airfoil, mesh.element_lengths, points.xi, points.weights, points.pretwist + collective, points.chord,
            description.ac_offset, root, frame.angular_velocity, np.zeros(3), air, gather(q_global, dof_map), zero,
            description.density, description.speed_of_sound,
        )

    converged = False
    for _ in range(max_iterations):
        loads = aero_at(q)
        applied = scatter_vector(loads.force, dof_map, mesh.n_dofs)
        structure = assemble_beam(mesh, frame, q, applied=applied)
        tangent = structure.stiffness - scatter_matrix(loads.stiffness, dof_map, mesh.n_dofs)
        step = np.linalg.solve(tangent, -structure.force) if np.all(np.isfinite(tangent)) else np.full(q.shape, np.nan)
        if not np.all(np.isfinite(step)):
            return q, np.nan, np.nan, False
        q = q + step
        if np.max(np.abs(step)) <= tolerance * (1.0 + np.max(np.abs(q))):
            converged = True
            break
    loads = aero_at(q)
    weights = points.weights * mesh.element_lengths[:, None]
    blade_force = np.einsum("eg,egi->i", weights, loads.force_frame)
    blade_moment = np.einsum("eg,egi->i", weights, np.cross(loads.position, loads.force_frame) + loads.moment_frame)
    blades = rotor.blades
    return q, blades * blade_force @ shaft_axis, -blades * blade_moment @ shaft_axis, converged


def elastic_freewheel_trim(
    config,
    description: aero.RotorAeroDescription,
    airfoil,
    airspeed,
    rotor_speed=None,
    gauss_points: int = 3,
    tolerance: float = 1e-10,
    max_iterations: int = 30,
) -> ElasticTrimResult:
    """Freewheeling trim of the elastic rotor in airplane mode (axial flow, so every blade has the
    same steady deflected state and the cyclic is zero by symmetry).

    The blade is ``config`` (``tiltti.config.Configuration`` with ``[rotor]`` and ``[blade]``, built by
    ``tiltti.structure.blade_mesh``); its aerodynamics take the airfoil, root cutout, aerodynamic
    centre and air of ``description`` and the chord and pretwist of the blade's section table.
    Per case: Newton (forward-difference Jacobian) on collective and inflow for zero torque and
    the momentum balance; inside, the steady deflection under centrifugal and aerodynamic loads
    (analytic aerodynamic tangent, :func:`tiltti.aero.element_aero_forces`), warm-started.
    """
    from tiltti.structure import blade_mesh

    rotor = config.rotor
    if rotor is None or config.blade is None:
        raise ValueError(f"{config.source}: elastic trim needs [rotor] and [blade] tables")
    length = rotor.radius_m - rotor.hub_radius_m
    mesh_for_pitch = lambda pitch: blade_mesh(config.blade, length, float(pitch))  # noqa: E731
    mesh0 = mesh_for_pitch(0.0)
    points = elastic_blade_aero_points(mesh0.element_lengths, config.blade.sections,
                                       description.root_cutout * rotor.radius_m - rotor.hub_radius_m, gauss_points)
    airspeed = np.atleast_1d(np.asarray(airspeed, dtype=np.float64))
    omega_all = np.broadcast_to(rotor.rotor_speed_rpm * np.pi / 30.0 if rotor_speed is None else rotor_speed,
                                airspeed.shape)
    n_case = airspeed.size
    out = {key: np.zeros(n_case) for key in ("collective", "induced", "thrust", "torque")}
    deflection = np.zeros((n_case, mesh0.n_dofs))
    residuals = np.zeros((n_case, 2))
    converged = np.zeros(n_case, dtype=bool)
    iterations = np.zeros(n_case, dtype=int)
    for k in range(n_case):
        omega, speed = float(omega_all[k]), float(airspeed[k])
        q_scale = aero.torque_scale(description, omega)
        t_scale = q_scale / description.radius
        x = np.array([np.arctan2(speed, 0.75 * omega * rotor.radius_m), 0.0])
        q_state = None

        def residual(unknowns, q_start):
            with np.errstate(over="ignore", invalid="ignore"):  # a diverging state is flagged below
                q, thrust, torque, ok = _elastic_rotor_state(config, mesh_for_pitch, points, airfoil, description,
                                                             omega, speed, unknowns[0], unknowns[1], q_start)
            momentum = momentum_thrust(unknowns[1], speed, 0.0, description.density, description.disk_area)
            return np.array([torque / q_scale, (thrust - momentum) / t_scale]), q, thrust, torque, ok

        ok_state = False
        for iteration in range(1, max_iterations + 1):
            r, q_next, thrust, torque, ok_state = residual(x, q_state)
            iterations[k] = iteration
            if not (ok_state and np.all(np.isfinite(r))):
                break  # no steady state here (e.g. no freewheeling state): flagged, not converged
            q_state = q_next
            if np.all(np.abs(r) <= tolerance):
                break
            steps = np.array([1e-7, 1e-7 * omega * rotor.radius_m])
            jacobian = np.zeros((2, 2))
            for j in range(2):
                probe = x.copy()
                probe[j] += steps[j]
                jacobian[:, j] = (residual(probe, q_state)[0] - r) / steps[j]
            if not np.all(np.isfinite(jacobian)) or np.linalg.det(jacobian) == 0.0:
                ok_state = False
                break
            delta = np.clip(-np.linalg.solve(jacobian, r), [-0.1, -0.05 * omega * rotor.radius_m],
                            [0.1, 0.05 * omega * rotor.radius_m])
            x = x + delta
        out["collective"][k], out["induced"][k] = x
        out["thrust"][k], out["torque"][k] = thrust, torque
        deflection[k] = np.nan if q_state is None else q_state
        residuals[k] = r
        converged[k] = ok_state and bool(np.all(np.abs(r) <= tolerance))
    momentum_valid = (out["thrust"] >= 0.0) | (airspeed + 2.0 * out["induced"] >= 0.0)
    return ElasticTrimResult(out["collective"], out["induced"], out["thrust"], out["torque"], deflection,
                             residuals, converged, momentum_valid, iterations)
