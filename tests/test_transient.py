"""The transient perturbation method on the coupled model, cross-checked against the eigenanalysis.

All tests use the reduced MTR-class baseline of tests/test_tiltrotor.py (wing 2, blades 2
elements: 75 DOFs) at 100 kt; its trim and multiblade linearization (~25 s) are shared by the
module. The full-size validation (219 DOFs, 50 revolutions at 90 steps per revolution) runs with
TILTTI_FULL=1.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from conftest import full_validation
from tiltti.config import builtin_model_path, load_configuration, replaced
from tiltti.coupled import multiblade_linearization, residual
from tiltti.integrate import TimeGrid
from tiltti.transient import (
    CHANNELS,
    TransientSettings,
    TrimTangent,
    blade_coordinate_tangent,
    run_transient,
    simulate,
    trimmed_condition,
    wing_mode_eigen,
)

AIRSPEED_KT = 100.0


def _reduced(config):
    """Fewer elements (wing 2, blades 2): the same physics, a fast test model."""
    config = replaced(config, "wing.elements", 2)
    config = replaced(config, "blade.node_station_m", [])
    return replaced(config, "blade.elements", 2)


@pytest.fixture(scope="module")
def reduced_config():
    return _reduced(load_configuration(builtin_model_path("mtr_baseline")))


@pytest.fixture(scope="module")
def linearized(reduced_config):
    condition = trimmed_condition(reduced_config, AIRSPEED_KT)
    system = multiblade_linearization(condition.model, condition.trim, condition.rotor_speed)
    return condition, system


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("mode", "lag", r"TransientSettings\.mode = 'lag'; allowed: beam, chord, torsion"),
        ("steps_per_revolution", 5, r"TransientSettings\.steps_per_revolution = 5; allowed: an integer in \[12"),
        ("steps_per_revolution", 90.0, r"TransientSettings\.steps_per_revolution = 90\.0"),
        ("record_revolutions", 0.0, r"TransientSettings\.record_revolutions = 0\.0; allowed: \[1"),
        ("amplitude_deg", -1.0, r"TransientSettings\.amplitude_deg = -1\.0; allowed: \(0, 10\]"),
        ("rho_inf", 1.5, r"TransientSettings\.rho_inf = 1\.5; allowed: \[0, 1\]"),
        ("cycles", 0.5, r"TransientSettings\.cycles = 0\.5"),
        ("newton_tolerance", 0.0, r"TransientSettings\.newton_tolerance = 0\.0; allowed: \(0"),
        ("max_newton_iterations", True, r"TransientSettings\.max_newton_iterations = True"),
    ],
)
def test_a_mis_set_field_is_named_with_its_value_and_range(field, value, match):
    with pytest.raises(ValueError, match=match):
        TransientSettings(**{field: value})


def test_default_excitation_follows_the_physics_brief():
    beam, chord, torsion = (TransientSettings(mode=m) for m in ("beam", "chord", "torsion"))
    assert (beam.control, chord.control, torsion.control) == ("cyclic_sin", "collective", "cyclic_sin")
    assert [math.degrees(s.amplitude_rad) for s in (beam, chord, torsion)] == pytest.approx([5.4, 2.0, 0.1])
    assert TransientSettings(amplitude_deg=1.0).amplitude_rad == pytest.approx(math.radians(1.0))
    assert (beam.record_revolutions, beam.steps_per_revolution) == (50.0, 90)


def test_rotated_trim_tangent_equals_the_residual_derivatives_at_another_azimuth(linearized):
    """The blade-coordinate tangent rebuilt from the multiblade system at psi = 1 rad (not where it
    was linearized) equals central differences of the residual along random directions: the
    multiblade system is time-invariant in axial flow. Tolerance 1e-5 of the directional
    derivative's norm: the finite-difference truncation of the linearization (steps 1e-6, 1e-5)
    and of this check (1e-6), relative to derivatives of order 1."""
    condition, system = linearized
    model, trim, speed = condition.model, condition.trim, condition.rotor_speed
    layout = model.layout
    psi = 1.0
    q = trim.q.copy()
    q[layout.azimuth] = psi
    zero = np.zeros(layout.n_dofs)
    rows = lambda x, v, a: residual(model, trim.controls, x, v, a, psi / speed)  # noqa: E731
    # the trim is a steady rotation: its residual vanishes at any azimuth (trim tolerance)
    assert np.max(np.abs(rows(q, trim.q_dot, zero))) < 1e-6
    tangent = blade_coordinate_tangent(layout, system, psi, speed)
    rng = np.random.default_rng(6)
    for slot, matrix in enumerate((tangent.stiffness, tangent.damping, tangent.mass)):
        direction = rng.standard_normal(layout.n_dofs)
        h = 1e-6
        plus, minus = [q.copy(), trim.q_dot.copy(), zero.copy()], [q.copy(), trim.q_dot.copy(), zero.copy()]
        plus[slot] += h * direction
        minus[slot] -= h * direction
        derivative = (rows(*plus) - rows(*minus)) / (2 * h)
        error = np.max(np.abs(derivative - matrix @ direction)) / np.max(np.abs(derivative))
        assert error < 1e-5, (slot, error)


@pytest.mark.slow
def test_internal_eigen_is_the_eigenanalysis_of_the_same_trim(linearized, reduced_config):
    """The wing modes from the transient module's own linearization equal those of
    tiltti.tiltrotor.eigenanalysis (same trim path, same linearization): to round-off."""
    from tiltti.tiltrotor import eigenanalysis

    condition, system = linearized
    mine = wing_mode_eigen(condition.config, condition.model, system)
    reference = eigenanalysis(reduced_config, AIRSPEED_KT)
    index = reference.wing_mode_index
    np.testing.assert_allclose(mine.frequency_hz, reference.frequency_hz[index], rtol=1e-9)
    np.testing.assert_allclose(mine.damping_ratio, reference.damping_ratio[index], rtol=1e-7, atol=1e-10)


def test_unexcited_trim_stays_put_and_every_step_converges(linearized):
    """Started from the trim without excitation, 3 revolutions at 30 steps per revolution: the
    wing-tip channels stay within 1e-9 m (rad) of the trim, the rotor speed within 1e-7 rad/s
    (the trim residual is ~2e-7 N against stiffnesses above 1e4 N/m, so the drift it can drive
    is ~1e-11 m), and every step ends with its residual below the stated Newton tolerance."""
    condition, system = linearized
    settings = TransientSettings(steps_per_revolution=30)
    dt = 2 * math.pi / condition.rotor_speed / settings.steps_per_revolution
    run = simulate(condition, system, condition.trim.controls, TimeGrid(0.0, dt, 90), settings)
    assert run.status == "ok"
    deviation = np.abs(run.channels - run.trim_channels).max(axis=0)
    tip = [CHANNELS.index(c) for c in ("beam_w", "chord_v", "torsion_phi")]
    assert np.all(deviation[tip] < 1e-9), deviation
    assert deviation[CHANNELS.index("rotor_speed")] < 1e-7
    assert run.step_residual_norm.size == 90
    assert np.all(run.step_residual_norm <= run.residual_tolerance)
    assert run.residual_tolerance == pytest.approx(settings.newton_tolerance * 10.6, rel=0.05)
