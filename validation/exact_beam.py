"""Exact natural frequencies of uniform cantilevers, independent of the finite elements.

* Closed forms (Euler-Bernoulli bending, St Venant torsion, bar extension) of a uniform
  cantilever: Blevins, "Formulas for Natural Frequency and Mode Shape" (1979), Table 8-1 (bending,
  clamped-free: beta_n L = 1.87510407, 4.69409113, 7.85475744) and Table 8-19 / 8-16 (torsion and
  axial, fixed-free: omega_n = (2n - 1) pi / (2 L) sqrt(stiffness / inertia)).
* Coupled flap bending-torsion of a uniform cantilever whose centre of mass lies a distance e
  ahead of the elastic axis (Euler-Bernoulli + St Venant; bending rotary inertia J_y optional):

      EI w'''' - J_y w''_tt... in harmonic form:
      EI W'''' + omega^2 J_y W'' - omega^2 m (W + e Phi) = 0
      GJ Phi'' + omega^2 (m e W + I_ea Phi) = 0,          I_ea = I_cg + m e^2,

  clamped at x = 0 (W = W' = Phi = 0), free at x = L (W'' = 0, EI W''' + omega^2 J_y W' = 0,
  Phi' = 0). Written as y' = A(omega) y with y = (W, W', W'', W''', Phi, Phi'), the solution is
  y(L) = expm(A L) y(0) exactly (constant coefficients); the three free-end conditions on the
  three free root values (W'', W''', Phi') give a 3x3 determinant D(omega) whose zeros are the
  natural frequencies (the transcendental frequency equation of Dunn & Banerjee / Bishop et al.
  in transfer-matrix form). D is real and entire in omega, so sign changes bracket every simple
  root; ``scipy.optimize.brentq`` refines each to machine precision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

#: beta_n L of the clamped-free Euler-Bernoulli beam (Blevins 1979, Table 8-1).
CANTILEVER_BETA_L: tuple[float, ...] = (1.8751040687119611, 4.6940911329741746, 7.8547574382376126)


def bending_frequencies_rad_s(stiffness: float, mass_per_length: float, length: float, count: int = 3) -> np.ndarray:
    """omega_n = (beta_n L)^2 sqrt(EI / (m L^4)) of the uniform clamped-free beam."""
    beta_l = np.asarray(CANTILEVER_BETA_L[:count])
    return beta_l**2 * np.sqrt(stiffness / (mass_per_length * length**4))


def fixed_free_rod_frequencies_rad_s(stiffness: float, inertia_per_length: float, length: float, count: int = 2):
    """omega_n = (2n - 1) pi / (2 L) sqrt(stiffness / inertia) (torsion: GJ, I_p; axial: EA, m)."""
    n = np.arange(1, count + 1)
    return (2 * n - 1) * np.pi / (2 * length) * np.sqrt(stiffness / inertia_per_length)


@dataclass(frozen=True)
class CoupledBeam:
    """Uniform cantilever with a chordwise CG offset coupling flap bending and torsion.

    Attributes: ``flap_stiffness`` EI (N m^2), ``torsion_stiffness`` GJ (N m^2),
    ``mass_per_length`` m (kg/m), ``cg_offset`` e (m, + toward the leading edge),
    ``torsional_inertia_cg`` I_cg (kg m, about the CG), ``flap_rotary_inertia`` J_y (kg m),
    ``length`` L (m).
    """

    flap_stiffness: float
    torsion_stiffness: float
    mass_per_length: float
    cg_offset: float
    torsional_inertia_cg: float
    length: float
    flap_rotary_inertia: float = 0.0

    def system_matrix(self, omega: float) -> np.ndarray:
        """A(omega) of y' = A y, y = (W, W', W'', W''', Phi, Phi')."""
        ei, gj, m, e = self.flap_stiffness, self.torsion_stiffness, self.mass_per_length, self.cg_offset
        i_ea = self.torsional_inertia_cg + m * e * e
        w2 = omega * omega
        a = np.zeros((6, 6))
        a[0, 1] = a[1, 2] = a[2, 3] = a[4, 5] = 1.0
        a[3, 0] = w2 * m / ei
        a[3, 2] = -w2 * self.flap_rotary_inertia / ei
        a[3, 4] = w2 * m * e / ei
        a[5, 0] = -w2 * m * e / gj
        a[5, 4] = -w2 * i_ea / gj
        return a

    def frequency_determinant(self, omega: float) -> float:
        """D(omega): free-end conditions applied to the root solutions with W'', W''', Phi' = 1."""
        transfer = scipy.linalg.expm(self.system_matrix(omega) * self.length)
        root_columns = transfer[:, [2, 3, 5]]
        shear = self.flap_stiffness * root_columns[3] + omega**2 * self.flap_rotary_inertia * root_columns[1]
        tip = np.vstack([root_columns[2], shear / self.flap_stiffness, root_columns[5]])
        return float(np.linalg.det(tip))

    def frequencies_rad_s(self, count: int, highest_rad_s: float, grid_points: int = 4000) -> np.ndarray:
        """The lowest ``count`` roots of D(omega) in (0, ``highest_rad_s``]."""
        grid = np.linspace(highest_rad_s / grid_points, highest_rad_s, grid_points)
        values = np.array([self.frequency_determinant(w) for w in grid])
        roots = []
        for i in np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0):
            roots.append(scipy.optimize.brentq(self.frequency_determinant, grid[i], grid[i + 1], xtol=1e-14, rtol=1e-15))
            if len(roots) == count:
                break
        if len(roots) < count:
            raise ValueError(f"found {len(roots)} roots below {highest_rad_s} rad/s, wanted {count}")
        return np.array(roots)
