"""Model parameters that vary over time inside one rollout: piecewise linear between knots.

A :class:`Profile` gives, for every set of a batch, knot times ``times`` [B, K] (s from the
start of the rollout, non-decreasing) and, for some model parameters (by field name),
their values at those knots ``values[name]`` [B, K]. Between knots a value is linear in
time; before the first knot and after the last it holds. Parameters not in the profile keep
their constant values. Both engines evaluate it at every control step (every physics step,
docs/model.md, reading 8), before the controller's update: :func:`values_at`.

A speed ramp is a profile of the seven speed parameters that follows a speed command
through the speed schedule (:func:`quadgait.workflows.ramp.speed_profile`). ``simulate(...,
profile=None)``, the default, takes the constant path, unchanged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from quadgait.errors import ParameterError

__all__ = ["Profile", "values_at", "values_over", "validate_profile", "fold_constant", "at_knots"]


class Profile(NamedTuple):
    """Knot times [B, K] (s) and, per varied model parameter (field name), its values [B, K]."""

    times: Any
    values: Mapping[str, Any]

    def size(self) -> int:
        return int(np.shape(self.times)[0])


def validate_profile(profile: Profile, batch: int, duration: float | None = None) -> Profile:
    """The profile as float NumPy arrays, checked: one line naming what is wrong otherwise."""
    from quadgait.model.params import PARAMETER_INFO

    times = np.asarray(profile.times, np.float64)
    if times.ndim == 1:
        times = np.broadcast_to(times, (batch, times.shape[0]))
    if times.ndim != 2 or times.shape[0] != batch or times.shape[1] < 1:
        raise ParameterError(f"profile times must be [B, K] with B = {batch}, got shape {np.shape(profile.times)}")
    if not np.all(np.isfinite(times)):
        raise ParameterError("profile knot times must be finite")
    if np.any(np.diff(times, axis=1) < 0):
        raise ParameterError("profile knot times must not decrease")
    if times[:, 0].min() < 0:
        raise ParameterError("profile knot times must be >= 0 s")
    if not profile.values:
        raise ParameterError("a profile needs at least one parameter")
    values = {}
    for name, v in profile.values.items():
        if name not in PARAMETER_INFO:
            raise ParameterError(f"profile parameter {name!r} is not a model parameter (field name)")
        a = np.asarray(v, np.float64)
        a = np.broadcast_to(a, times.shape) if a.ndim == 1 and a.shape[0] == times.shape[1] else a
        if a.shape != times.shape:
            raise ParameterError(f"profile values of {name} must be [B, K] like its times, got {np.shape(v)}")
        if not np.all(np.isfinite(a)):
            raise ParameterError(f"profile values of {name} must be finite")
        values[name] = np.ascontiguousarray(a)
    return Profile(np.ascontiguousarray(times), values)


def values_at(profile: Profile, t: Any, xp: Any = np) -> dict[str, Any]:
    """Each profiled parameter at time ``t``.

    NumPy (``xp=np``): ``times`` [B, K], ``t`` a scalar -> {name: [B]}, all sets at once.
    JAX (``xp=jax.numpy``): one set's ``times`` [K], ``t`` a scalar -> {name: scalar} (vmap it).
    """
    if xp is np:
        return {n: v[0] for n, v in values_over(profile, np.asarray([t], np.float64)).items()}
    return {n: xp.interp(t, profile.times, v) for n, v in profile.values.items()}


def values_over(profile: Profile, ts: np.ndarray) -> dict[str, np.ndarray]:
    """Each profiled parameter at each of the times ``ts`` [T] (NumPy; ``times`` [B, K]) -> {name: [T, B]}.

    The same numbers as :func:`values_at` at each time (it is this with one time); an engine
    evaluates a block of steps at once.
    """
    times = profile.times
    B, K = times.shape
    if K == 1:
        return {n: np.broadcast_to(v[:, 0], (len(ts), B)) for n, v in profile.values.items()}
    t = np.asarray(ts, np.float64)[:, None]  # [T, 1]
    # Segment k holds times[k] <= t < times[k + 1]; before the first knot and after the last the value holds.
    k = np.clip((times[None, :, :] <= t[:, :, None]).sum(axis=2) - 1, 0, K - 2)  # [T, B]
    rows = np.arange(B)[None, :]
    t0, t1 = times[rows, k], times[rows, k + 1]
    span = t1 - t0
    w = np.clip(np.divide(t - t0, span, out=np.zeros(span.shape), where=span > 0), 0.0, 1.0)
    return {n: v[rows, k] + w * (v[rows, k + 1] - v[rows, k]) for n, v in profile.values.items()}


def fold_constant(params, profile: Profile):
    """(params, profile) with every parameter that does not change in time moved into ``params``
    (fields [B]); the profile is None when none is left, so a constant profile takes the constant path."""
    varying, fixed = {}, {}
    for name, v in profile.values.items():
        (fixed if np.all(v == v[:, :1]) else varying)[name] = v
    if fixed:
        params = dataclasses.replace(params, **{n: np.asarray(v[:, 0], np.asarray(getattr(params, n)).dtype)
                                                for n, v in fixed.items()})
    return params, (Profile(profile.times, varying) if varying else None)


def at_knots(params, profile: Profile):
    """The parameter sets at every knot of every set: fields [B * K] (set-major), for checks."""
    B, K = profile.times.shape
    out = {f.name: np.repeat(np.asarray(getattr(params, f.name)), K) for f in dataclasses.fields(params)}
    out.update({n: v.reshape(-1) for n, v in profile.values.items()})
    return dataclasses.replace(params, **out)
