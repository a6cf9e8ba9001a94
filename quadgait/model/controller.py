"""The controller of one body: feedback -> CPG -> swing rule -> PD, as a pair of pure functions.

:func:`make_controller` returns a :class:`Controller` ``(init, apply)`` in the style of
optax's ``GradientTransformation``: ``init(key) -> CPGState`` draws a start state,
``apply(state, sensors, dt, params=None) -> (state, Command)`` is one control update with
``params`` (the controller's own when None; an engine passes a profile's values of this step
instead of building a new controller):

1. hip feedback feed1 = +/- k1 (theta - theta_0) (Eq. 10) and loading feedback
   feed2_f = -k2 N (main-text Eq. 1; docs/model.md, reading 5), from ``sensors``;
2. the CPG advanced over ``dt`` (Eqs. 1-7; :func:`quadgait.model.cpg.integrate`);
3. swing while y_f > y_e (docs/model.md, reading 3);
4. PD torques and forces with the phase's targets and gains (Eqs. 8-9).

It is the one controller of quadgait: the fused MJX rollout calls it inside ``jax.vmap``
(JAX, float32, one set), the MuJoCo C engine calls it on NumPy arrays (float64, all B sets
at once: sensors and parameter fields [B, 4], see :func:`per_set`). The array
library follows the arguments (:func:`quadgait.model.cpg.namespace`): JAX as soon as the state,
the sensors or the parameters are JAX arrays (or traced), NumPy otherwise.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import numpy as np

from quadgait import _choices
from quadgait.model import control, cpg
from quadgait.model.params import PARAMETER_INFO, Params

__all__ = ["Sensors", "Command", "Controller", "make_controller", "per_set"]


class Sensors(NamedTuple):
    """What the controller reads from the body, each [..., 4] in leg order LF, LH, RF, RH."""

    hip_angle: Any  # theta_i (rad), from the vertical, + with the foot ahead (docs/model.md, reading 4)
    hip_velocity: Any  # dtheta_i/dt (rad/s)
    knee_length: Any  # l_i (m), the linear joint's length (docs/model.md, reading 6)
    knee_velocity: Any  # dl_i/dt (m/s)
    load: Any  # leg load signal N_i (N): foot normal force by default (docs/model.md, reading 5)


class Command(NamedTuple):
    """What the controller sends to the actuators, each [..., 4]."""

    hip_torque: Any  # tau_i (N m), Eq. (8)
    knee_force: Any  # F_i (N), Eq. (9)
    swing: Any  # bool: the CPG's phase that chose the targets and gains


class Controller(NamedTuple):
    """A pair of pure functions: ``init(key) -> CPGState``, ``apply(state, sensors, dt, params=None) -> (state, Command)``."""

    init: Callable[[jax.Array], cpg.CPGState]
    apply: Callable[..., tuple[cpg.CPGState, Command]]


def make_controller(
    params: Params | None = None,
    *,
    start: str = _choices.CPG_START,
    integrator: str = _choices.CPG_INTEGRATOR,
    substeps: int = 1,
    swing_rule: str = _choices.SWING_RULE,
) -> Controller:
    """The controller with default parameters ``params`` (Table 1 fields: scalars, or [B, 4] arrays for a
    NumPy batch, :func:`per_set`; None: ``apply`` must be given them).

    ``start`` is the CPG start of ``init`` (:func:`quadgait.model.cpg.initial_state`);
    ``integrator`` and ``substeps`` how ``apply`` advances the CPG over one control step
    (:data:`quadgait.model.cpg.INTEGRATORS`; feedback held over the step); ``swing_rule`` which
    output picks the swing targets and gains (:data:`quadgait.model.cpg.SWING_RULES`).
    """
    if swing_rule not in cpg.SWING_RULES:
        raise ValueError(f"unknown swing rule {swing_rule!r}; use one of {', '.join(cpg.SWING_RULES)}")
    if integrator not in cpg.INTEGRATORS:
        raise ValueError(f"unknown CPG integrator {integrator!r}; use one of {', '.join(cpg.INTEGRATORS)}")

    def init(key: jax.Array) -> cpg.CPGState:
        return cpg.initial_state(key, start)

    default = params

    def apply(state: cpg.CPGState, sensors: Sensors, dt: float, params: Params | None = None
              ) -> tuple[cpg.CPGState, Command]:
        params = default if params is None else params
        if params is None:
            raise ValueError("this controller was made without parameters: pass them to apply")
        xp = cpg.namespace(state, sensors, params)  # jax.numpy if any of them is JAX (or traced), else NumPy
        theta, dtheta = sensors.hip_angle, sensors.hip_velocity
        feed_e, feed1_f = control.hip_feedback(params, theta)  # Eq. (10)
        feed_f = feed1_f + control.load_feedback(params, sensors.load)  # feed2 (docs/model.md, reading 5)
        nxt = cpg.integrate(state, params, feed_e, feed_f, dt, method=integrator, substeps=substeps, xp=xp)  # Eqs. 1-7
        swing = cpg.in_swing(nxt, xp, swing_rule)  # docs/model.md, reading 3 (or its alternative)
        tau = control.hip_torque(params, swing, theta, dtheta, xp)  # Eq. (8)
        force = control.knee_force(params, swing, sensors.knee_length, sensors.knee_velocity, xp)  # Eq. (9)
        return nxt, Command(tau, force, swing)

    return Controller(init, apply)


def per_set(params: Params, dtype: Any = np.float64) -> Params:
    """A batch's fields (each [B]) as contiguous [B, 4] NumPy arrays of ``dtype``, one column per leg.

    Every parameter is equal for all legs (docs/model.md, reading 7), so the columns repeat it;
    a [B, 4] operand keeps NumPy's loops contiguous, where a broadcast [B, 1] one makes
    them run B inner loops of 4 (slower: docs/performance.md, "Design choices").
    """
    return dataclasses.replace(
        params,
        **{f: np.repeat(np.asarray(getattr(params, f), dtype).reshape(-1, 1), 4, axis=1) for f in PARAMETER_INFO},
    )
