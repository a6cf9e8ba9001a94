"""The CPG network (Eqs. 1-7), the swing rule, the PD laws (Eqs. 8-9) and the feedback (Eq. 10, feed2)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quadgait.model import control, cpg
from quadgait.model.params import TABLE1

simulate_network = jax.jit(cpg.simulate_network, static_argnames=("duration", "dt", "literal_sign"))
DT = 1e-4


def _onsets(y_e: np.ndarray, after: float) -> list[np.ndarray]:
    on = (y_e[1:] > 0) & (y_e[:-1] <= 0)
    return [t[t > after] for t in (np.nonzero(on[:, i])[0] * DT for i in range(4))]


def _phases(times: list[np.ndarray]) -> tuple[float, np.ndarray]:
    lf = times[0]
    period = float(np.diff(lf).mean())
    ref = lf[0]
    phases = np.array([((t[t >= ref][0] - ref) / period) % 1.0 for t in times])
    return period, phases


@pytest.mark.parametrize("seed", [0, 7])
def test_isolated_network_settles_into_a_trot(seed):
    """docs/model.md, reading 2: LF with RH, LH with RF, LF against RF; period about 1.69 s."""
    state = cpg.initial_state(jax.random.key(seed))
    _, y_e = simulate_network(TABLE1, state, duration=16.0, dt=DT)
    period, phases = _phases(_onsets(np.asarray(y_e), after=10.0))
    circ = lambda a, b: abs((a - b + 0.5) % 1.0 - 0.5)  # noqa: E731
    assert circ(phases[3], 0.0) < 0.05  # RH with LF
    assert circ(phases[1], 0.5) < 0.05  # LH half a cycle from LF
    assert circ(phases[2], 0.5) < 0.05  # RF against LF
    assert 1.6 < period < 1.8


def test_literal_sign_of_eq1_diverges():
    """Seed Eq. (1) as printed (-sum p y with negative p) is excitatory and blows up."""
    state = cpg.initial_state(jax.random.key(0))
    final, _ = simulate_network(TABLE1, state, duration=5.0, dt=DT, literal_sign=True)
    assert not np.all(np.isfinite(np.asarray(final.u_extensor)))
    final_ok, _ = simulate_network(TABLE1, state, duration=5.0, dt=DT)
    assert np.all(np.isfinite(np.asarray(final_ok.u_extensor)))
    assert np.max(np.abs(np.asarray(final_ok.u_extensor))) < 10


def test_uncoupled_half_center_period():
    """With alpha = beta = 0 each leg runs alone, faster than the coupled network (0.96 s)."""
    p = TABLE1.replace(alpha=0.0, beta=0.0)
    _, y_e = simulate_network(p, cpg.initial_state(jax.random.key(1)), duration=12.0, dt=DT)
    period, _ = _phases(_onsets(np.asarray(y_e), after=6.0))
    assert 0.9 < period < 1.05


def test_derivatives_by_hand():
    state = cpg.CPGState(
        jnp.array([1.0, 0.0, 0.5, -0.2]),
        jnp.array([0.0, 0.8, 0.1, 0.3]),
        jnp.array([0.2, 0.1, 0.0, 0.4]),
        jnp.array([0.3, 0.0, 0.2, 0.1]),
    )
    feed_e = jnp.array([0.1, 0.0, 0.0, 0.0])
    feed_f = jnp.array([0.0, -0.5, 0.0, 0.0])
    d = cpg.derivatives(state, TABLE1, feed_e, feed_f)
    # Leg 1 (LF) extensor: -u + beta*y_e(LH) + alpha*y_e(RF) + gamma*y_f(LF) + s - b v + feed
    y_e = np.maximum(np.asarray(state.u_extensor), 0)
    y_f = np.maximum(np.asarray(state.u_flexor), 0)
    rhs = -1.0 + (-0.8) * y_e[1] + (-0.3) * y_e[2] + (-2.0) * y_f[0] + 1.71 - 3.0 * 0.2 + 0.1
    assert float(d.u_extensor[0]) == pytest.approx(rhs / 0.0473, rel=1e-5)
    # Leg 2 (LH) flexor: -u + beta*y_f(LF) + alpha*y_f(RH) + gamma*y_e(LH) + s - b v + feed
    rhs = -0.8 + (-0.8) * y_f[0] + (-0.3) * y_f[3] + (-2.0) * y_e[1] + 1.71 - 3.0 * 0.0 - 0.5
    assert float(d.u_flexor[1]) == pytest.approx(rhs / 0.0473, rel=1e-5)
    # Fatigue, Eq. (2): T_a dv/dt = -v + y
    assert float(d.v_extensor[0]) == pytest.approx((-0.2 + 1.0) / 0.6, rel=1e-5)
    assert float(d.v_extensor[3]) == pytest.approx((-0.4 + 0.0) / 0.6, rel=1e-5)


def test_coupling_matrix_is_eq7():
    p, q = cpg.coupling_matrices(TABLE1)
    a, b, g = -0.3, -0.8, -2.0
    np.testing.assert_allclose(
        np.asarray(p), [[0, b, a, 0], [b, 0, 0, a], [a, 0, 0, b], [0, a, b, 0]], rtol=1e-6
    )
    np.testing.assert_allclose(np.asarray(q), g * np.eye(4), rtol=1e-6)


def test_swing_when_flexor_dominates():
    state = cpg.CPGState(
        jnp.array([0.5, 0.0, -1.0, 0.2]),
        jnp.array([0.4, 0.3, -0.5, 0.2]),
        jnp.zeros(4),
        jnp.zeros(4),
    )
    # y_e = [0.5, 0, 0, 0.2], y_f = [0.4, 0.3, 0, 0.2]: only LH has y_f > y_e.
    np.testing.assert_array_equal(np.asarray(cpg.in_swing(state)), [False, True, False, False])


def test_hip_pd_by_hand():
    swing = jnp.array([True, False, True, False])
    angle = jnp.array([0.2, 0.1, -0.3, 0.0])
    vel = jnp.array([1.0, -2.0, 0.0, 0.5])
    tau = np.asarray(control.hip_torque(TABLE1, swing, angle, vel))
    np.testing.assert_allclose(
        tau,
        [
            7.6 * (1.05 - 0.2) - 1.0 * 1.0,
            8.13 * (-0.7 - 0.1) - 1.0 * -2.0,
            7.6 * (1.05 + 0.3),
            8.13 * (-0.7 - 0.0) - 1.0 * 0.5,
        ],
        rtol=1e-5,
    )


def test_knee_pd_by_hand():
    swing = jnp.array([True, False, False, True])
    length = jnp.array([0.10, 0.12, 0.13, 0.057])
    vel = jnp.array([0.1, -0.2, 0.0, 0.0])
    force = np.asarray(control.knee_force(TABLE1, swing, length, vel))
    np.testing.assert_allclose(
        force,
        [1860 * (0.057 - 0.10) - 40 * 0.1, 1970 * (0.13 - 0.12) - 40 * -0.2, 0.0, 0.0],
        rtol=1e-5,
        atol=1e-4,
    )


def test_hip_feedback_by_hand():
    angle = jnp.array([0.0, -0.262, 0.5, -1.0])
    e, f = control.hip_feedback(TABLE1, angle)
    np.testing.assert_allclose(np.asarray(e), 3.0 * (np.asarray(angle) + 0.262), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(np.asarray(f), -np.asarray(e), rtol=1e-6)


def test_load_feedback_inhibits_the_flexor_of_a_loaded_leg():
    load = jnp.array([0.0, 10.0, 25.0, 1.0])
    np.testing.assert_allclose(
        np.asarray(control.load_feedback(TABLE1, load)), [0.0, -0.8, -2.0, -0.08], rtol=1e-6, atol=1e-9
    )
