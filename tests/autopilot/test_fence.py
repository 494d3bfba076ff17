"""The geofence (autopilot.fence) and what the mode logic does on a breach; the FENCE items' zones
(sitl.mavlink.missions.fence_zones). No socket."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from autopilot import frames
from autopilot.events import texts
from autopilot.fence import FenceAction, FenceSettings, FenceType, FenceZones, breaches, inside_polygon
from autopilot.modes import Mode, ModeLogic, ModeSettings
from autopilot.modes.auto import rtl_settings
from autopilot.setpoint import SETPOINT_POSITION
from sitl.mavlink.missions import MissionItem, fence_zones

HOME = np.zeros(3)
SQUARE = np.array([[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]])
CONCAVE = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [5.0, 3.0], [0.0, 10.0]])  # a notch from above


@pytest.mark.parametrize(
    "point, inside", [((0.0, 0.0), True), ((9.9, 9.9), True), ((10.1, 0.0), False), ((0.0, -12.0), False)]
)
def test_a_point_in_a_square(point, inside) -> None:
    assert inside_polygon(np.array(point), SQUARE) == inside


def test_a_concave_polygon_has_its_notch_outside() -> None:
    assert inside_polygon(np.array([2.0, 1.0]), CONCAVE) and inside_polygon(np.array([9.0, 8.0]), CONCAVE)
    assert not inside_polygon(np.array([5.0, 6.0]), CONCAVE)  # in the notch


def test_each_fence_kind_and_the_margin() -> None:
    settings = FenceSettings(enabled=True, alt_max_m=20.0, radius_m=50.0, margin_m=2.0)
    zones = FenceZones(inclusion_polygons=(SQUARE * 3.0,), exclusion_circles=((5.0, 5.0, 2.0),))
    assert breaches(settings, zones, np.array([0.0, 0.0, 10.0]), HOME) == FenceType.NONE
    assert breaches(settings, zones, np.array([0.0, 0.0, 20.5]), HOME) == FenceType.ALT_MAX
    assert breaches(settings, zones, np.array([5.5, 5.0, 10.0]), HOME) == FenceType.POLYGON  # in the exclusion
    assert breaches(settings, zones, np.array([31.0, 0.0, 10.0]), HOME) == FenceType.POLYGON  # out of the square
    assert breaches(settings, FenceZones(), np.array([40.0, 31.0, 10.0]), HOME) == FenceType.CIRCLE  # 50.6 m out
    assert breaches(settings, zones, np.array([29.0, 0.0, 10.0]), HOME, margin_m=2.0) == FenceType.POLYGON
    only_altitude = FenceSettings(enabled=True, types=FenceType.ALT_MAX, alt_max_m=20.0)
    assert breaches(only_altitude, zones, np.array([500.0, 0.0, 10.0]), HOME) == FenceType.NONE


def _fly_out(action: int) -> ModeLogic:
    """GUIDED at 5 m, then 40 m north against a 30 m circle: the breach and what follows."""
    logic = ModeLogic(ModeSettings(fence=FenceSettings(enabled=True, action=action, radius_m=30.0)))
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    logic.arm(0.0, [])
    logic.takeoff(5.0, 0.0, HOME)
    position = np.array([0.0, 0.0, 5.0])
    logic.update(0.0, position, False, 0.0)
    logic.goto(np.array([40.0, 0.0, 5.0]), 0.0)
    t = 0.0
    while t < 30.0 and logic.mode == Mode.GUIDED:
        command = logic.update(t, position, False, 0.0)
        position = command.target.sample(t)[SETPOINT_POSITION].copy()
        t += 0.05
    return logic


def test_a_breach_switches_to_rtl_land_or_brake_as_fence_action_says() -> None:
    rtl = _fly_out(FenceAction.RTL_OR_LAND)
    assert rtl.mode == Mode.RTL and "Fence breached: circle" in texts(rtl.events)
    assert texts(rtl.events).index("Fence breached: circle") < texts(rtl.events).index("Mode RTL")
    assert _fly_out(FenceAction.LAND).mode == Mode.LAND
    assert _fly_out(FenceAction.BRAKE_OR_LAND).mode == Mode.BRAKE
    report = _fly_out(FenceAction.REPORT_ONLY)
    assert report.mode == Mode.GUIDED and report.fence_monitor.count == 1


def test_arming_is_refused_outside_an_enabled_fence_and_rtl_stays_under_its_ceiling() -> None:
    logic = ModeLogic(ModeSettings(fence=FenceSettings(enabled=True, radius_m=30.0, alt_max_m=12.0, margin_m=2.0)))
    assert logic.fence_failures(np.array([0.0, 31.0, 0.0])) == ["Fence: vehicle outside fence"]
    assert logic.fence_failures(np.array([0.0, 29.0, 0.0])) == []
    assert rtl_settings(logic).rtl_altitude_m == 10.0  # RTL_ALT 15 m under a 12 m ceiling less its margin


def test_fence_items_become_zones_in_the_seed_frame() -> None:
    lat0, lon0 = 35.7126, 139.7620

    def item(seq: int, command: int, north: float, east: float, param1: float) -> MissionItem:
        lat, lon = frames.global_from_local(lat0, lon0, north, east)
        return MissionItem(
            seq,
            M.MAV_FRAME_GLOBAL,
            command,
            param1=param1,
            x=int(round(lat * 1e7)),
            y=int(round(lon * 1e7)),
            mission_type=M.MAV_MISSION_TYPE_FENCE,
        )

    vertex = M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    items = (
        item(0, vertex, 30.0, -30.0, 4),
        item(1, vertex, 30.0, 30.0, 4),
        item(2, vertex, -30.0, 30.0, 4),
        item(3, vertex, -30.0, -30.0, 4),
        item(4, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 10.0, 0.0, 3.0),
    )
    zones = fence_zones(items, lat0, lon0)
    assert len(zones.inclusion_polygons) == 1 and len(zones.exclusion_circles) == 1
    np.testing.assert_allclose(zones.inclusion_polygons[0][0], [30.0, 30.0], atol=0.02)  # seed Y = −east
    x, y, radius = zones.exclusion_circles[0]
    assert (x, y, radius) == pytest.approx((10.0, 0.0, 3.0), abs=0.02)
