"""The benchmark: its NumPy baseline is faithful to the JAX laws, and a quick run returns every figure.

Behaviour only, never timings (the machine is shared).
"""

from __future__ import annotations

import dataclasses
import json
import math

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from quadgait import bench, control, cpg
from quadgait import params as P
from quadgait.body import default_body

RATE_KEYS = (
    "fused_steps_per_s",
    "mjx_physics_steps_per_s",
    "mjx_physics_replay_steps_per_s",
    "rollout_steps_per_s",
    "rollout_replay_steps_per_s",
)
SCALAR_KEYS = ("python_loop_steps_per_s", "compile_s", "compile_cached_s", "bytes_per_set")


def _random_params(rng: np.random.Generator) -> P.Params:
    """Table 1 with every field scaled by a random factor in [0.5, 1.5] (signs kept)."""
    fields = {name: float(v) * rng.uniform(0.5, 1.5) for name, v in P.to_dict(P.TABLE1).items()}
    return P.Params(**fields).validate()


def _random_state(rng: np.random.Generator) -> cpg.CPGState:
    u = rng.uniform(-1.0, 1.5, (2, 4)).astype(np.float32)  # both signs: the ramp [u]^+ matters
    v = rng.uniform(0.0, 1.0, (2, 4)).astype(np.float32)
    return cpg.CPGState(u[0], u[1], v[0], v[1])


def test_numpy_cpg_matches_jax_derivatives():
    rng = np.random.default_rng(1)
    for _ in range(10):
        params = _random_params(rng)
        state = _random_state(rng)
        feed_e = rng.normal(0.0, 1.0, 4).astype(np.float32)
        feed_f = rng.normal(0.0, 1.0, 4).astype(np.float32)
        want = cpg.derivatives(state, params, jnp.asarray(feed_e), jnp.asarray(feed_f))
        got = bench.numpy_derivatives(tuple(np.asarray(x, np.float64) for x in state), bench.numpy_params(params),
                                      feed_e.astype(np.float64), feed_f.astype(np.float64))
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, np.asarray(w), rtol=1e-4, atol=1e-3)
        np.testing.assert_array_equal(bench.numpy_in_swing(state), np.asarray(cpg.in_swing(state)))


def test_numpy_pd_and_feedback_match_jax():
    rng = np.random.default_rng(2)
    for _ in range(10):
        params = _random_params(rng)
        p = bench.numpy_params(params)
        swing = rng.random(4) < 0.5
        angle, dangle = rng.uniform(-1.5, 1.5, 4), rng.normal(0.0, 5.0, 4)
        length, dlength = rng.uniform(0.0, 0.2, 4), rng.normal(0.0, 1.0, 4)
        load = rng.uniform(0.0, 30.0, 4)
        f32 = lambda x: jnp.asarray(x, jnp.float32)  # noqa: E731
        np.testing.assert_allclose(
            bench.numpy_hip_torque(p, swing, angle, dangle),
            np.asarray(control.hip_torque(params, jnp.asarray(swing), f32(angle), f32(dangle))),
            rtol=1e-4, atol=1e-3,
        )
        np.testing.assert_allclose(
            bench.numpy_knee_force(p, swing, length, dlength),
            np.asarray(control.knee_force(params, jnp.asarray(swing), f32(length), f32(dlength))),
            rtol=1e-4, atol=1e-2,
        )
        for g, w in zip(bench.numpy_hip_feedback(p, angle), control.hip_feedback(params, f32(angle))):
            np.testing.assert_allclose(g, np.asarray(w), rtol=1e-4, atol=1e-4)
        np.testing.assert_allclose(
            bench.numpy_load_feedback(p, load), np.asarray(control.load_feedback(params, f32(load))),
            rtol=1e-4, atol=1e-4,
        )


def test_numpy_foot_loads_carry_the_weight_when_standing():
    """Held upright by the stance PD (hips at 0), the four feet carry the body's weight."""
    body = default_body()
    m = body.mj_model
    d = mujoco.MjData(m)
    d.qpos[:] = body.home_qpos
    p = {**bench.numpy_params(P.TABLE1), "hip_target_stance": 0.0}  # hold the legs vertical
    stance = np.zeros(4, bool)
    feet = {int(g): i for i, g in enumerate(body.foot_geoms)}
    for _ in range(800):
        d.ctrl[body.hip_actuator] = bench.numpy_hip_torque(p, stance, d.qpos[body.hip_qpos], d.qvel[body.hip_dof])
        d.ctrl[body.knee_actuator] = bench.numpy_knee_force(p, stance, d.qpos[body.knee_qpos], d.qvel[body.knee_dof])
        mujoco.mj_step(m, d)
    loads = bench.numpy_foot_loads(m, d, feet)
    assert np.all(loads > 0)
    assert math.isclose(loads.sum(), body.total_mass * 9.81, rel_tol=0.05)


def test_numpy_controller_walks_in_mujoco_c():
    """The baseline is the same closed loop: Table 1 keeps the trunk up and moves forward."""
    out = bench.python_loop(default_body(), P.TABLE1, steps=1500, seed=3)
    assert out["trunk_height_end_m"] > 0.15
    assert 0.5 < out["speed_m_s"] < 2.0
    assert out["steps_per_s"] > 0 and out["mj_step_only_steps_per_s"] > 0


def test_physics_baselines_get_the_rollout_s_solver_settings():
    body = default_body()
    config = bench.bench_config(20)
    assert float(bench._Physics(body, config, 2, 20).model.opt.tolerance) == pytest.approx(body.mj_model.opt.tolerance)
    full = bench._Physics(body, dataclasses.replace(config, solver_tolerance=0.0, solver_iterations=3), 2, 20)
    assert float(full.model.opt.tolerance) == 0.0 and full.model.opt.iterations == 3


@pytest.fixture(scope="module")
def quick_result():
    return bench.run_benchmark(quick=True, progress=False)


def test_quick_benchmark_returns_every_figure(quick_result):
    r = quick_result
    batches = r["settings"]["batches"]
    for key in RATE_KEYS:
        assert isinstance(r[key], dict) and r[key], key
        assert all(math.isfinite(v) and v > 0 for v in r[key].values()), (key, r[key])
    for key in ("fused_steps_per_s", "mjx_physics_steps_per_s", "mjx_physics_replay_steps_per_s",
                "mjx_physics_full_solver_steps_per_s"):
        assert sorted(r[key]) == batches
        assert all(math.isfinite(v) and v > 0 for v in r[key].values()), (key, r[key])
    for key in SCALAR_KEYS:
        assert math.isfinite(r[key]) and r[key] > 0, (key, r[key])
    assert r["record_bytes_per_set"] > 0
    ratios = r["ratios"]
    for key in ("fused_over_rollout", "fused_over_rollout_replay", "fused_over_python_loop", "compile_cached_s"):
        assert math.isfinite(ratios[key]) and ratios[key] > 0, key
    for key in ("controller_overhead", "controller_overhead_vs_replay", "controller_overhead_vs_full_solver"):
        assert sorted(ratios[key]) == batches
        assert all(math.isfinite(v) for v in ratios[key].values())
    assert set(r["meets_goals"]) == set(bench.GOALS)
    m = r["machine"]
    assert m["cpu_count"] >= 1 and m["jax"] and m["mujoco"] and m["device"]
    assert r["detail"]["fused"][batches[0]]["diverged"] == 0


def test_quick_benchmark_json_round_trip_and_report(quick_result):
    text = json.dumps(quick_result)
    back = json.loads(text)
    assert set(back) == set(quick_result)
    for result in (quick_result, back):
        report = bench.format_report(result)
        assert "fused" in report and "python loop" in report and "compile" in report
        assert "vs all iterations" in report
