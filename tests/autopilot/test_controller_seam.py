"""The controller seam (autopilot.controllers): a controller is one module registered once, and a flight compiles
and carries only the one it flies. A test-only hover PD (tests/controllers/hover_pd.py), named in
TILTROTOR_CONTROLLERS, is seen by ``tiltrotor-sim fly --controller``, by the vehicle's CTRL_TYPE and by a campaign's
``controller`` factor with no edit anywhere else; without it, each refuses the name."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from autopilot.controller import autopilot_config, new_memory, new_workspace
from autopilot.controllers import CONTROLLERS, ENVIRONMENT_VARIABLE, REGISTRY, controller_of
from autopilot.controllers.cascade import CascadeConfig, CascadeMemory
from autopilot.controllers.fl import FlConfig, FlMemory
from autopilot.gaits import load_gait
from autopilot.setpoint import SETPOINT_SIZE

PLUGIN = "tests.controllers.hover_pd"


def _python(code: str, plugin: bool = True) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop(ENVIRONMENT_VARIABLE, None)
    if plugin:
        env[ENVIRONMENT_VARIABLE] = PLUGIN
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)


def test_a_flight_carries_only_its_controllers_parts() -> None:
    gait = load_gait("walk").with_scale(3)
    for name, config_type, memory_type in (("fl", FlConfig, FlMemory), ("cascade", CascadeConfig, CascadeMemory)):
        config = autopilot_config(gait, controller=name)
        assert type(config.control) is config_type and controller_of(config) is REGISTRY[name]
        assert config.controller == CONTROLLERS[name]
        memory, work = new_memory(np.zeros(SETPOINT_SIZE), config), new_workspace(config)
        assert type(memory.control) is memory_type
        assert type(work.control) is type(REGISTRY[name].new_workspace())


FLY = """
import json, sys
from sitl.offline.sim_cli import main
sys.exit(main(["fly", "--controller", "hover_pd", "--gait", "fixed:0,0,0,0", "--reference", "hover",
               "--duration", "3", "--json"]))
"""


@pytest.mark.long
@pytest.mark.subprocess
def test_the_command_line_flies_a_registered_controller() -> None:
    done = _python(FLY)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["controller"] == "hover_pd" and result["ticks"] == 3000
    assert result["sup_error_m"] < 0.05  # it holds the hover, level, over a gait that does not tilt
    refused = _python(FLY, plugin=False)
    assert refused.returncode == 2 and "invalid choice: 'hover_pd'" in refused.stderr


PARAMETER = """
import json
import numpy as np
from autopilot.controllers import CONTROLLERS
from autopilot.modes import Command, Motors
from autopilot.parameter_table import BY_NAME, build_configuration, check_value
from autopilot.targets import hold
from sitl.simulated_vehicle import SimulatedVehicle
number = CONTROLLERS["hover_pd"]
check_value("CTRL_TYPE", number)
configuration = build_configuration({"CTRL_TYPE": number, "GAIT_TYPE": 0})
vehicle = SimulatedVehicle(configuration, 150.0)
vehicle.advance(500, Command(Motors.FLYING, hold(np.array([0.0, 0.0, 1.0]), 0.0, 0.0)))
print(json.dumps({"number": number, "max": BY_NAME["CTRL_TYPE"].maximum, "controller": configuration.choice.controller,
                  "z": float(vehicle.state[2]), "help": BY_NAME["CTRL_TYPE"].description}))
"""


@pytest.mark.long
@pytest.mark.subprocess
def test_the_vehicle_parameter_selects_a_registered_controller() -> None:
    done = _python(PARAMETER)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["number"] == 2 == result["max"] and result["controller"] == "hover_pd"
    assert "2 hover_pd" in result["help"] and result["z"] > 0.0  # the vehicle flew it: it climbed off the ground
    refused = _python("from autopilot.parameter_table import check_value; check_value('CTRL_TYPE', 2)", plugin=False)
    assert refused.returncode == 1 and "CTRL_TYPE" in refused.stderr


CAMPAIGN = """
import json
from sitl.offline.campaign.flights import fly_batch
from sitl.offline.campaign.spec import spec_from_text
spec = spec_from_text('''
[campaign]
duration_s = 2.0
draws = 1
[factors]
gait = "trot"
period_s = 2.0
reference = "hover"
controller = ["fl", "hover_pd"]
''', "seam")
rows = fly_batch(spec.plan(), spec.metrics, "test", spec.spec_hash)
print(json.dumps([[row["controller"], row["status"], row["ticks"]] for row in rows]))
"""


@pytest.mark.long
@pytest.mark.subprocess
def test_a_campaign_factor_names_a_registered_controller() -> None:
    done = _python(CAMPAIGN)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == [["fl", "ok", 2000], ["hover_pd", "ok", 2000]]
    refused = _python(CAMPAIGN, plugin=False)
    assert refused.returncode == 1 and "hover_pd" in refused.stderr


@pytest.mark.subprocess
def test_a_controller_module_that_cannot_be_imported_is_named() -> None:
    env = {**os.environ, ENVIRONMENT_VARIABLE: "tests.controllers.no_such_module"}
    done = subprocess.run(
        [sys.executable, "-c", "import autopilot.controllers"], capture_output=True, text=True, env=env, timeout=120
    )
    assert done.returncode == 1 and "TILTROTOR_CONTROLLERS: cannot import controller module" in done.stderr
    assert "tests.controllers.no_such_module" in done.stderr
