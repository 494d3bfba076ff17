"""gcs-plan: QGroundControl .plan files (surveys included) converted to the QGC WPL 110 missions the vehicle loads."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as M

from gcs_scripts.plan import PlanError, load_plan, plan_mission
from sitl.mavlink.missions import load_wpl, wpl_text
from tests.examples import examples

SURVEY = Path(__file__).resolve().parents[2] / "docs" / "examples" / "survey.plan"


def _plan() -> dict:
    return json.loads(SURVEY.read_text())


def test_the_survey_plan_becomes_home_then_every_item_in_upload_order() -> None:
    """Home from plannedHomePosition; the takeoff; the survey's own items (camera trigger on, eight transect
    waypoints, trigger off) in its place; the RTL. A null param is NaN; positions are the file's to 1e-7 degree."""
    items = load_plan(SURVEY)
    assert [item.seq for item in items] == list(range(13))
    assert [item.command for item in items] == [16, 22, 206] + [16] * 8 + [206, 20]
    home = _plan()["mission"]["plannedHomePosition"]
    assert (items[0].x, items[0].y, items[0].z) == (round(home[0] * 1e7), round(home[1] * 1e7), home[2])
    assert math.isnan(items[1].param4) and items[1].z == 10.0
    transect = _plan()["mission"]["items"][1]["TransectStyleComplexItem"]["Items"]
    for item, source in zip(items[3:11], transect[1:9], strict=True):
        assert item.x == round(source["params"][4] * 1e7) and item.y == round(source["params"][5] * 1e7)
    assert items[2].param1 == 5.0 and items[11].param1 == 0.0


def test_a_do_jump_names_the_sequence_number_of_its_doJumpId() -> None:
    plan = _plan()
    mission_items = plan["mission"]["items"]
    for item in [mission_items[0], *mission_items[1]["TransectStyleComplexItem"]["Items"], mission_items[2]]:
        item["doJumpId"] += 100  # ids unlike the sequence numbers
    mission_items.insert(
        2, {"type": "SimpleItem", "command": 177, "frame": 2, "doJumpId": 99, "params": [104, 2, 0, 0, 0, 0, 0]}
    )  # doJumpId 104: the survey's second waypoint, item 4
    items = plan_mission(plan)
    jump = next(item for item in items if item.command == M.MAV_CMD_DO_JUMP)
    assert jump.seq == 12 and jump.param1 == 4.0 and jump.param2 == 2.0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda p: p.update(fileType="Mission"), "not a QGroundControl plan"),
        (lambda p: p["mission"].pop("plannedHomePosition"), "plannedHomePosition"),
        (lambda p: p["mission"]["items"][1].pop("TransectStyleComplexItem"), r"items\[1\]: complex item 'survey'"),
        (lambda p: p["mission"]["items"][0].update(command=31000), r"items\[0\]: command 31000.*UNSUPPORTED"),
        (lambda p: p["mission"]["items"][0]["params"].pop(), r"items\[0\]: params must be a list of 7"),
        (
            lambda p: p["mission"]["items"][1]["TransectStyleComplexItem"]["Items"][3]["params"].__setitem__(4, 95.0),
            r"Items\[3\].*INVALID_PARAM5_X",
        ),
        (
            lambda p: p["mission"]["items"].append(
                {"type": "SimpleItem", "command": 177, "frame": 2, "params": [77, 1, 0, 0, 0, 0, 0]}
            ),
            "DO_JUMP to doJumpId 77",
        ),
    ],
)
def test_a_bad_plan_is_refused_naming_the_item_and_the_reason(change, message: str) -> None:
    plan = _plan()
    change(plan)
    with pytest.raises(PlanError, match=message):
        plan_mission(plan, "survey.plan")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**9), 10**9) | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda children: st.lists(children, max_size=6) | st.dictionaries(st.text(max_size=12), children, max_size=6),
    max_leaves=30,
)


@settings(max_examples=examples(300), deadline=None)
@given(st.data())
def test_any_document_converts_or_is_refused_with_a_plan_error(data: st.DataObject) -> None:
    """Arbitrary JSON, and the survey with one value anywhere replaced by arbitrary JSON: converted, or a PlanError;
    never another exception."""
    plan = _plan()
    if data.draw(st.booleans()):
        plan = data.draw(json_values)
    else:
        node, key = plan, None
        for _ in range(data.draw(st.integers(1, 6))):
            children = list(node.keys()) if isinstance(node, dict) else list(range(len(node)))
            if not children:
                break
            key = data.draw(st.sampled_from(children))
            if not isinstance(node[key], (dict, list)):
                break
            parent, node = node, node[key]
            node = copy.copy(node)
            parent[key] = node
        if isinstance(node, (dict, list)) and key is not None:
            children = list(node.keys()) if isinstance(node, dict) else list(range(len(node)))
            if children:
                node[data.draw(st.sampled_from(children))] = data.draw(json_values)
    try:
        items = plan_mission(plan)
    except PlanError:
        return
    assert items[0].seq == 0 and [item.seq for item in items] == list(range(len(items)))


@pytest.mark.subprocess  # gcs-plan's one real process: its exit status
def test_the_command_writes_a_file_the_vehicle_loads(tmp_path: Path) -> None:
    out = tmp_path / "survey.waypoints"
    done = subprocess.run(
        [sys.executable, "-m", "gcs_scripts.plan", str(SURVEY), "--out", str(out)], capture_output=True, text=True
    )
    assert done.returncode == 0 and "12 items and home written" in done.stdout
    assert wpl_text(load_wpl(out)) == wpl_text(load_plan(SURVEY))  # (NaN params compare unequal as items)
    bad = tmp_path / "bad.plan"
    bad.write_text("{")
    done = subprocess.run([sys.executable, "-m", "gcs_scripts.plan", str(bad)], capture_output=True, text=True)
    assert done.returncode == 2 and "bad.plan: not JSON" in done.stderr and not bad.with_suffix(".waypoints").exists()
