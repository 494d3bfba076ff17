"""``gcs-plan``: a QGroundControl ``.plan`` file converted to a QGC WPL 110 mission, which ``sitl-tiltrotor --mission``
loads and MAVProxy's ``wp load`` uploads.

The ``.plan`` format is QGroundControl's JSON (docs.qgroundcontrol.com, "Plan File Format"): ``mission.items`` holds
``SimpleItem`` objects (command, frame, seven params, autoContinue, doJumpId) and ``ComplexItem`` objects (a survey, a
corridor scan, a structure scan), whose ``TransectStyleComplexItem.Items`` are the simple items QGroundControl itself
uploads for them. ``mission.plannedHomePosition`` [lat, lon, alt AMSL] becomes item 0 (home, as ArduPilot's). The
sequence numbers count up from 1 in the order QGroundControl uploads them, and a DO_JUMP's param1, which names a
``doJumpId`` in the file, becomes the sequence number of that item, as QGroundControl converts it on upload. A null
param (QGroundControl's NaN) stays NaN, MAVLink's "not set". Every item must be one the vehicle accepts
(:func:`sitl.mavlink.missions.check_item`); the first that is not is named, with its place in the file.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.missions import GLOBAL_FRAMES, MissionItem, check_item, save_wpl

M = mavlink2


class PlanError(ValueError):
    """A ``.plan`` file that cannot be converted; the message names the file, the item and what is wrong."""


def _number(value: Any) -> float:
    """A param of a ``.plan`` item: a number, or null for NaN (QGroundControl writes NaN as null)."""
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"a param must be a number or null, got {value!r}")
    return float(value)


def _simple_items(items: list[Any], where: str) -> list[tuple[dict[str, Any], str]]:
    """Each SimpleItem of ``items`` in upload order (a ComplexItem's own items in its place), with where it is."""
    out: list[tuple[dict[str, Any], str]] = []
    for index, item in enumerate(items):
        place = f"{where}[{index}]"
        if not isinstance(item, dict):
            raise PlanError(f"{place}: an item must be an object")
        kind = item.get("type")
        if kind == "SimpleItem":
            out.append((item, place))
        elif kind == "ComplexItem":
            transect = item.get("TransectStyleComplexItem")
            inner = transect.get("Items") if isinstance(transect, dict) else None
            if not isinstance(inner, list):
                name = item.get("complexItemType", "?")
                raise PlanError(f"{place}: complex item {name!r} has no TransectStyleComplexItem.Items to fly")
            out.extend(_simple_items(inner, f"{place}.TransectStyleComplexItem.Items"))
        else:
            raise PlanError(f"{place}: unknown item type {kind!r} (SimpleItem or ComplexItem)")
    return out


def plan_mission(plan: dict[str, Any], source: str = "plan") -> tuple[MissionItem, ...]:
    """The mission of a parsed ``.plan`` document as the vehicle's items, item 0 home (raises :class:`PlanError`)."""
    if not isinstance(plan, dict) or plan.get("fileType") != "Plan":
        raise PlanError(f"{source}: not a QGroundControl plan (fileType must be 'Plan')")
    mission = plan.get("mission")
    if not isinstance(mission, dict) or not isinstance(mission.get("items"), list):
        raise PlanError(f"{source}: no mission.items")
    home = mission.get("plannedHomePosition")
    if not (isinstance(home, list) and len(home) == 3 and all(isinstance(v, (int, float)) for v in home)):
        raise PlanError(f"{source}: mission.plannedHomePosition must be [lat, lon, alt]")
    items = [
        MissionItem(
            0,
            M.MAV_FRAME_GLOBAL,
            M.MAV_CMD_NAV_WAYPOINT,
            current=1,
            x=round(home[0] * 1e7),
            y=round(home[1] * 1e7),
            z=float(home[2]),
        )
    ]
    simple = _simple_items(mission["items"], f"{source}: mission.items")
    seq_of_jump_id: dict[int, int] = {}
    for seq, (item, _) in enumerate(simple, start=1):
        if isinstance(item.get("doJumpId"), int):
            seq_of_jump_id[item["doJumpId"]] = seq
    for seq, (item, place) in enumerate(simple, start=1):
        try:
            params = item.get("params")
            if not isinstance(params, list) or len(params) != 7:
                raise ValueError("params must be a list of 7")
            p1, p2, p3, p4, x, y, z = (_number(v) for v in params)
            command, frame = int(item["command"]), int(item["frame"])
        except (KeyError, TypeError, ValueError) as error:
            raise PlanError(f"{place}: {error}") from None
        if command == M.MAV_CMD_DO_JUMP:
            if int(p1) not in seq_of_jump_id:
                raise PlanError(f"{place}: DO_JUMP to doJumpId {p1:g}, which no item has")
            p1 = float(seq_of_jump_id[int(p1)])
        if frame in GLOBAL_FRAMES:
            x = round((0.0 if math.isnan(x) else x) * 1e7)
            y = round((0.0 if math.isnan(y) else y) * 1e7)
        else:
            x, y = (0 if math.isnan(v) else round(v) for v in (x, y))
        converted = MissionItem(
            seq,
            frame,
            command,
            autocontinue=int(bool(item.get("autoContinue", True))),
            param1=p1,
            param2=p2,
            param3=p3,
            param4=p4,
            x=int(x),
            y=int(y),
            z=z,
        )
        result = check_item(converted)
        if result != M.MAV_MISSION_ACCEPTED:
            name = M.enums["MAV_MISSION_RESULT"][result].name
            raise PlanError(f"{place}: command {command} in frame {frame}: the vehicle answers {name}")
        items.append(converted)
    return tuple(items)


def load_plan(path: Path) -> tuple[MissionItem, ...]:
    """The mission of the ``.plan`` file at ``path`` (raises :class:`PlanError`, or ``OSError`` when unreadable)."""
    try:
        document = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise PlanError(f"{path}: not JSON: {error}") from None
    return plan_mission(document, str(path))


def main(argv: list[str] | None = None) -> int:
    """``gcs-plan PLAN [--out FILE]``: write the plan's mission as QGC WPL 110 (default: beside it, .waypoints)."""
    parser = argparse.ArgumentParser(
        prog="gcs-plan", description="Convert a QGroundControl .plan mission (surveys included) to QGC WPL 110"
    )
    parser.add_argument("plan", type=Path, help="the .plan file")
    parser.add_argument("--out", type=Path, help="the .waypoints file to write (default: PLAN with .waypoints)")
    args = parser.parse_args(argv)
    out = args.out or args.plan.with_suffix(".waypoints")
    try:
        items = load_plan(args.plan)
        save_wpl(out, items)
    except PlanError as error:
        print(f"gcs-plan: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"gcs-plan: error: {error.filename}: {error.strerror}", file=sys.stderr)
        return 1
    print(f"gcs-plan: {len(items) - 1} items and home written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
