"""quadgait: a JAX-vectorised batch gait explorer for the quadruped of Fukuoka, Habu & Fukui (2015).

Four half-center CPGs (Eqs. 1-7), PD-controlled legs (Eqs. 8-9), hip feedback (Eq. 10)
and leg loading feedback (one controller, :mod:`quadgait.controller`), fused with MuJoCo
MJX physics and vmapped over parameter sets, or stepped with MuJoCo C physics in threads
(``SimConfig(engine="mujoco")``).
"""

from quadgait import devices as _devices

_devices.configure()  # one CPU device per core, before JAX starts its backend (quadgait.devices)

from quadgait._version import __version__  # noqa: E402
from quadgait.body import (  # noqa: E402
    BODY_PARAMETERS,
    LEGS,
    Body,
    BodyBatch,
    default_body,
    load,
    variants,
)
from quadgait.controller import Command, Controller, Sensors, make_controller  # noqa: E402
from quadgait.cpg import CPGState  # noqa: E402
from quadgait.errors import BodyError, ConfigError, ParameterError, QuadgaitError  # noqa: E402
from quadgait.params import (  # noqa: E402
    PARAMETER_INFO,
    TABLE1,
    Params,
    batch,
    grid,
    resolve_name,
    with_overrides,
)
from quadgait.sim import ENGINES, Recording, Rollout, SimConfig, make_rollout, simulate  # noqa: E402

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
    "make_rollout",
    "resolve_name",
    "simulate",
    "variants",
    "with_overrides",
]
