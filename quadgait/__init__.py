"""quadgait: a JAX-vectorised batch gait explorer for the quadruped of Fukuoka, Habu & Fukui (2015).

Four half-center CPGs (Eqs. 1-7), PD-controlled legs (Eqs. 8-9), hip feedback (Eq. 10)
and leg loading feedback (one controller, :mod:`quadgait.model.controller`), fused with MuJoCo
MJX physics and vmapped over parameter sets, or stepped with MuJoCo C physics in threads
(``SimConfig(engine="mujoco")``).

``import quadgait`` sets the number of XLA CPU devices (:func:`quadgait.devices.configure`):
one per usable CPU core, so that a batch is split over the cores. Before JAX is imported
this only sets ``$JAX_NUM_CPU_DEVICES``; after JAX's backend has started it changes nothing.
``QUADGAIT_CPU_DEVICES=1`` in the environment keeps one device, ``=N`` asks for N.

The public names below (:data:`__all__`) are imported on first use (PEP 562), so that
``import quadgait`` and ``quadgait --help`` do not import JAX or MuJoCo;
``from quadgait import simulate`` works as usual.
"""

import importlib as _importlib

from quadgait import devices as _devices

_devices.configure()  # one CPU device per core, before JAX starts its backend (quadgait.devices)

from quadgait._version import __version__  # noqa: E402

# Public name -> the submodule that defines it (imported on first access).
_EXPORTS = {
    "BODY_PARAMETERS": "body",
    "LEGS": "body",
    "Body": "body",
    "BodyBatch": "body",
    "default_body": "body",
    "load": "body",
    "variants": "body",
    "Command": "model.controller",
    "Controller": "model.controller",
    "Sensors": "model.controller",
    "make_controller": "model.controller",
    "CPGState": "model.cpg",
    "Env": "engines.mjx",
    "EnvState": "engines.mjx",
    "make_env": "engines.mjx",
    "BodyError": "errors",
    "ConfigError": "errors",
    "ParameterError": "errors",
    "QuadgaitError": "errors",
    "PARAMETER_INFO": "model.params",
    "TABLE1": "model.params",
    "Params": "model.params",
    "batch": "model.params",
    "grid": "model.params",
    "resolve_name": "model.params",
    "with_overrides": "model.params",
    "ENGINES": "engines.common",
    "Recording": "engines.common",
    "Rollout": "engines.common",
    "SimConfig": "config",
    "make_rollout": "engines.mjx",
    "simulate": "engines.simulate",
}
# The flat modules of quadgait 0.4 under their old names (``from quadgait import sweep`` still
# works), each now in its layer's subpackage (docs/api.md, Modules); imported on first access.
_SUBMODULES = {
    "body": "body", "cache": "cache", "errors": "errors",
    "params": "model.params", "cpg": "model.cpg", "control": "model.control", "controller": "model.controller",
    "profile": "model.profile", "paramfile": "inputs.paramfile", "schedule": "inputs.schedule",
    "sim": "engines.simulate", "env": "engines.mjx", "mujoco_engine": "engines.mujoco_c",
    "gait": "analysis.gait", "windows": "analysis.windows", "summary": "analysis.summary",
    "sweep": "workflows.sweep", "ramp": "workflows.ramp", "search": "workflows.search", "atlas": "workflows.atlas",
    "headline": "workflows.headline", "distributed": "workflows.distributed",
    "plot": "viz.plot", "heatmap": "viz.heatmap", "render": "viz.render",
}

__all__ = [
    "__version__",
    "BODY_PARAMETERS",
    "LEGS",
    "Body",
    "BodyBatch",
    "BodyError",
    "CPGState",
    "Command",
    "ConfigError",
    "Controller",
    "ENGINES",
    "Env",
    "EnvState",
    "PARAMETER_INFO",
    "ParameterError",
    "Params",
    "QuadgaitError",
    "Recording",
    "Rollout",
    "Sensors",
    "SimConfig",
    "TABLE1",
    "batch",
    "default_body",
    "grid",
    "load",
    "make_controller",
    "make_env",
    "make_rollout",
    "resolve_name",
    "simulate",
    "variants",
    "with_overrides",
]


def __getattr__(name: str):
    """A public name (or a formerly eager submodule), imported on first access and cached."""
    if name in _EXPORTS:
        value = getattr(_importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    elif name in _SUBMODULES:
        value = _importlib.import_module(f"{__name__}.{_SUBMODULES[name]}")
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
