"""What a controller is (:class:`Controller`), apart from the registry (:mod:`autopilot.controllers`) so that each
controller's module can build its own."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple


class Controller(NamedTuple):
    """A controller's parts. ``name``: its name on the command lines and in campaign specs; ``summary``: one line for
    the parameter table; ``config_type``: the record its ``build`` returns (the loop is specialised on it);
    ``build(gait, choice, params, spec, gains, step_s, servo)``: its configuration; ``new_memory()``,
    ``new_workspace()``: fresh ones; ``step``: the compiled tick, ``step(config, memory, work, nav, setpoint, time_s,
    tilt_rate, out)`` over the shared :class:`autopilot.controller.AutopilotConfig`, memory and workspace (its own
    parts in their ``control`` fields)."""

    name: str
    summary: str
    config_type: type
    build: Callable[..., Any]
    new_memory: Callable[[], Any]
    new_workspace: Callable[[], Any]
    step: Callable[..., None]
