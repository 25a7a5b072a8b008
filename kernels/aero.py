"""Quasi-steady section loads with C81 table lookup, batched over cases (Taichi, float64).

Numpy reference: ``tiltti.aero.section_loads`` (formulas in its module docstring). Arrays are
batch-major ``[case, point, ...]``: a point is one aerodynamic Gauss point of any blade or wing
panel, with its kinematics resolved in its carrier frame. The case loop is the outermost (parallel)
loop; everything inside it is serial.

Table arrays (``tiltti.c81.pack_airfoil``): ``alpha_grid[3, n_alpha_max]`` (degrees),
``mach_grid[3, n_mach_max]``, ``counts[3, 2]`` (n_alpha, n_mach of lift, drag, moment) and
``values[3, n_alpha_max, n_mach_max]``.
"""


import taichi as ti


@ti.func
def _cell(grid: ti.template(), k: ti.i32, n: ti.i32, x: ti.f64):
    """Cell index, local coordinate (edge-held) of ``x`` on grid row ``k`` of length ``n``."""
    index = 0
    local = 0.0
    if n > 1:
        held = ti.min(ti.max(x, grid[k, 0]), grid[k, n - 1])
        low = 0
        high = n - 1  # invariant: grid[low] <= held, and held < grid[high] unless at the top edge
        while high - low > 1:
            middle = (low + high) // 2
            if grid[k, middle] <= held:
                low = middle
            else:
                high = middle
        index = low
        local = (held - grid[k, low]) / (grid[k, low + 1] - grid[k, low])
    return index, local


@ti.func
def _lookup(alpha_grid: ti.template(), mach_grid: ti.template(), counts: ti.template(),
            values: ti.template(), k: ti.i32, alpha_deg: ti.f64, mach: ti.f64) -> ti.f64:
    """Bilinear table value of coefficient ``k`` (0 lift, 1 drag, 2 moment)."""
    n_alpha = counts[k, 0]
    n_mach = counts[k, 1]
    ia, ta = _cell(alpha_grid, k, n_alpha, alpha_deg)
    im, tm = _cell(mach_grid, k, n_mach, mach)
    ja = ti.min(ia + 1, n_alpha - 1)
    jm = ti.min(im + 1, n_mach - 1)
    low_alpha = (1.0 - tm) * values[k, ia, im] + tm * values[k, ia, jm]
    high_alpha = (1.0 - tm) * values[k, ja, im] + tm * values[k, ja, jm]
    return (1.0 - ta) * low_alpha + ta * high_alpha


@ti.kernel
def section_loads_kernel(
    air_velocity: ti.types.ndarray(dtype=ti.f64, ndim=3),
    section_velocity: ti.types.ndarray(dtype=ti.f64, ndim=3),
    orientation: ti.types.ndarray(dtype=ti.f64, ndim=4),
    angular_velocity_x: ti.types.ndarray(dtype=ti.f64, ndim=2),
    chord: ti.types.ndarray(dtype=ti.f64, ndim=2),
    ac_offset: ti.types.ndarray(dtype=ti.f64, ndim=2),
    lift_factor: ti.types.ndarray(dtype=ti.f64, ndim=2),
    density: ti.types.ndarray(dtype=ti.f64, ndim=1),
    speed_of_sound: ti.types.ndarray(dtype=ti.f64, ndim=1),
    alpha_grid: ti.types.ndarray(dtype=ti.f64, ndim=2),
    mach_grid: ti.types.ndarray(dtype=ti.f64, ndim=2),
    counts: ti.types.ndarray(dtype=ti.i32, ndim=2),
    values: ti.types.ndarray(dtype=ti.f64, ndim=3),
    force: ti.types.ndarray(dtype=ti.f64, ndim=3),
    moment: ti.types.ndarray(dtype=ti.f64, ndim=3),
    state: ti.types.ndarray(dtype=ti.f64, ndim=3),
):
    """Loads per unit span at every point: ``force``/``moment`` ``[case, point, 3]`` in the carrier
    frame; ``state[case, point, :]`` = alpha (rad), Mach, cl, cd, cm."""
    n_case = air_velocity.shape[0]
    n_point = air_velocity.shape[1]
    ti.loop_config(block_dim=1)
    for case in range(n_case):
        rho = density[case]
        sound = speed_of_sound[case]
        for p in range(n_point):
            rel0 = air_velocity[case, p, 0] - section_velocity[case, p, 0]
            rel1 = air_velocity[case, p, 1] - section_velocity[case, p, 1]
            rel2 = air_velocity[case, p, 2] - section_velocity[case, p, 2]
            # section frame: w_j = sum_i R[i, j] rel_i
            wy = orientation[case, p, 0, 1] * rel0 + orientation[case, p, 1, 1] * rel1 + orientation[case, p, 2, 1] * rel2
            wz = orientation[case, p, 0, 2] * rel0 + orientation[case, p, 1, 2] * rel1 + orientation[case, p, 2, 2] * rel2
            c = chord[case, p]
            y_ac = ac_offset[case, p]
            wz += angular_velocity_x[case, p] * (0.5 * c - y_ac)
            speed = ti.sqrt(wy * wy + wz * wz)
            alpha = ti.atan2(wz, -wy)
            mach = speed / sound
            alpha_deg = alpha * (180.0 / 3.141592653589793)
            alpha_deg = alpha_deg + 180.0
            alpha_deg = alpha_deg - 360.0 * ti.floor(alpha_deg / 360.0) - 180.0
            cl = _lookup(alpha_grid, mach_grid, counts, values, 0, alpha_deg, mach)
            cd = _lookup(alpha_grid, mach_grid, counts, values, 1, alpha_deg, mach)
            cm = _lookup(alpha_grid, mach_grid, counts, values, 2, alpha_deg, mach)
            k = 0.5 * rho * c
            cl_eff = cl * lift_factor[case, p]
            fy = k * speed * (cl_eff * wz + cd * wy)
            fz = k * speed * (-cl_eff * wy + cd * wz)
            mx = k * c * speed * speed * cm + y_ac * fz
            for i in range(3):
                force[case, p, i] = orientation[case, p, i, 1] * fy + orientation[case, p, i, 2] * fz
                moment[case, p, i] = orientation[case, p, i, 0] * mx
            state[case, p, 0] = alpha
            state[case, p, 1] = mach
            state[case, p, 2] = cl
            state[case, p, 3] = cd
            state[case, p, 4] = cm
