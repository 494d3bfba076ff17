"""The controllers, each a component registered once: its own configuration (built from the gait, the choice of law,
the vehicle's parameters and a :class:`~autopilot.gains.ControlSpec`), memory, workspace and compiled step, writing
the shared outputs (:mod:`autopilot.control_outputs`).

- :mod:`autopilot.controllers.fl`: the seed's feedback linearization with its decoupler (``fl``);
- :mod:`autopilot.controllers.cascade`: the baseline cascade (``cascade``; :mod:`autopilot.cascade`).

A flight compiles and carries only the controller it flies: its configuration, memory and workspace are records of
their own types inside :class:`autopilot.controller.AutopilotConfig` and its memory, so the compiled loop is
specialised (and cached) per controller, and :func:`control_step` picks the controller's step from the type of its
configuration while the loop is compiled, not at every tick.

Adding a controller is one module that builds a :class:`Controller` and one line in :data:`BUILT_IN`. A controller
outside the package (a test's, a user's experiment) is registered by naming its module in the environment variable
``TILTROTOR_CONTROLLERS`` (comma-separated; each module calls :func:`register` when imported), read once when this
registry is imported, so the command lines, the vehicle's CTRL_TYPE and the campaign factors all see it.
"""

from __future__ import annotations

import importlib
import os
from typing import Any

from numba.core.extending import overload

from autopilot.controllers import cascade, fl
from autopilot.controllers.base import Controller
from autopilot.kernel import OPTIONS

ENVIRONMENT_VARIABLE = "TILTROTOR_CONTROLLERS"


#: The controllers of the package, in CTRL_TYPE's order.
BUILT_IN: tuple[Controller, ...] = (fl.CONTROLLER, cascade.CONTROLLER)
_REGISTERED: list[Controller] = list(BUILT_IN)


def register(controller: Controller) -> None:
    """Add ``controller`` after the others (its CTRL_TYPE number is the next one); a name taken is an error."""
    if any(c.name == controller.name for c in _REGISTERED):
        raise ValueError(f"a controller named {controller.name!r} is already registered")
    if any(c.config_type is controller.config_type for c in _REGISTERED):
        raise ValueError(f"controller {controller.name!r}: its configuration type is another controller's")
    _REGISTERED.append(controller)


def _load_plugins(names: str) -> None:
    for module in filter(None, (n.strip() for n in names.split(","))):
        try:
            importlib.import_module(module)
        except ImportError as error:
            raise ImportError(f"{ENVIRONMENT_VARIABLE}: cannot import controller module {module!r}: {error}") from error


_load_plugins(os.environ.get(ENVIRONMENT_VARIABLE, ""))

#: Every controller by name, in CTRL_TYPE's order (the built-in ones, then those of ``TILTROTOR_CONTROLLERS``).
REGISTRY: dict[str, Controller] = {c.name: c for c in _REGISTERED}
#: Each controller's CTRL_TYPE number by name.
CONTROLLERS: dict[str, int] = {name: number for number, name in enumerate(REGISTRY)}


def controller_of(config: Any) -> Controller:
    """The controller whose configuration ``config`` (its record, or an AutopilotConfig carrying it) is."""
    control = getattr(config, "control", config)
    for controller in _REGISTERED:
        if type(control) is controller.config_type:
            return controller
    raise TypeError(f"no controller has the configuration type {type(control).__name__}")


def control_step(config: Any, memory: Any, work: Any, nav: Any, setpoint: Any, time_s: float, tilt_rate: Any, out: Any):
    """The tick of the controller that ``config.control`` configures (see :class:`Controller`); chosen from its type
    when compiled, by :func:`controller_of` when run uncompiled."""
    controller_of(config).step(config, memory, work, nav, setpoint, time_s, tilt_rate, out)


@overload(control_step, jit_options=OPTIONS)  # type: ignore[arg-type]  # numba's stub types its options narrowly
def _compiled_control_step(config, memory, work, nav, setpoint, time_s, tilt_rate, out):
    control_type = dict(zip(config.fields, config.types))["control"]
    step = next(c.step for c in _REGISTERED if c.config_type is control_type.instance_class)

    def run(config, memory, work, nav, setpoint, time_s, tilt_rate, out):
        step(config, memory, work, nav, setpoint, time_s, tilt_rate, out)

    return run
