"""PD control of each leg and the sensory feedback to its CPG, Eqs. (8)-(10) and feed2.

Pure functions over arrays of the four legs (LF, LH, RF, RH), [..., 4]; ``swing`` is the
bool from :func:`quadgait.model.cpg.in_swing` (docs/model.md, reading 3). Written once for NumPy and
JAX, like :mod:`quadgait.model.cpg`: the array library follows the arguments.
"""

from __future__ import annotations

from typing import Any

from quadgait.model.cpg import namespace
from quadgait.model.params import Params

__all__ = ["hip_torque", "knee_force", "hip_feedback", "load_feedback"]


def hip_torque(params: Params, swing: Any, angle: Any, velocity: Any, xp: Any = None) -> Any:
    """Shoulder/hip PD torque tau_i = Kp (theta_d - theta) - Kv dtheta/dt, Eq. (8).

    Swing or stance target and gains by the CPG's phase (docs/model.md, reading 3); theta is
    from the vertical, positive with the foot ahead of the hip (reading 4).
    """
    xp = xp or namespace(swing, angle, velocity, params)
    target = xp.where(swing, params.hip_target_swing, params.hip_target_stance)
    kp = xp.where(swing, params.hip_kp_swing, params.hip_kp_stance)
    kv = xp.where(swing, params.hip_kd_swing, params.hip_kd_stance)
    return kp * (target - angle) - kv * velocity


def knee_force(params: Params, swing: Any, length: Any, velocity: Any, xp: Any = None) -> Any:
    """Linear elbow/knee PD force F_i = Kp (l_d - l) - Kv dl/dt, Eq. (9).

    l is the prismatic joint's present length along the leg (docs/model.md, reading 6).
    """
    xp = xp or namespace(swing, length, velocity, params)
    target = xp.where(swing, params.knee_target_swing, params.knee_target_stance)
    kp = xp.where(swing, params.knee_kp_swing, params.knee_kp_stance)
    kv = xp.where(swing, params.knee_kd_swing, params.knee_kd_stance)
    return kp * (target - length) - kv * velocity


def hip_feedback(params: Params, angle: Any) -> tuple[Any, Any]:
    """Hip angle feedback feed1_e = k1 (theta - theta_0), feed1_f = -k1 (theta - theta_0), Eq. (10)."""
    e = params.hip_feedback_gain * (angle - params.hip_origin)
    return e, -e


def load_feedback(params: Params, load: Any) -> Any:
    """Leg loading feedback to the flexor, feed2_f = -k2 N_i (main-text Eq. 1; docs/model.md, reading 5).

    ``load`` is the leg's load signal in newtons (the foot's normal ground reaction force
    by default, 0 in the air): a loaded leg's flexor is inhibited, so it does not lift off.
    """
    return -params.load_feedback_gain * load
