"""A run's parameters resolved once (`ebus_sim.config.parameters.resolve`): the typed objects the
batch engine takes and the flat ROS view the graph's nodes take say the same, for every shipped
scenario: the view read back the way a node reads it gives the typed objects again."""

from __future__ import annotations

import json

import pytest

from ebus_msgs_py import params as node_params
from ebus_msgs_py.run_params import ECU_RUN_PARAMS, EcuRun, split_run_params
from ebus_plant.scenario_wiring import PLANT_RUN_PARAMS, PlantScenario
from ebus_sim.config.parameters import ECUS, NODES, _node_classes, node_parameters, resolve
from ebus_sim.config.scenario import load, shipped_scenarios


@pytest.mark.parametrize("name", shipped_scenarios())
def test_the_flat_view_reads_back_as_the_typed_parameters(name: str) -> None:
    scenario, _ = load(name)
    params = resolve(scenario, "proposed_plus", {"plant": {"sensor.noise_seed": 7}})
    flat = params.ros()
    classes = _node_classes()
    for node in NODES:
        run, calibration = split_run_params(
            flat[node], PLANT_RUN_PARAMS if node == "plant" else ECU_RUN_PARAMS
        )
        assert node_params.load(classes[node], calibration) == getattr(params, node)
        assert run["mode"] == "lockstep"
        if node == "plant":
            assert PlantScenario.from_run_params(run) == params.plant_scenario
        else:
            faults = json.loads(run["can_faults"])
            assert EcuRun(faults, run["stop_at_s"], run["stop_kill"]) == params.ecu_runs[node]
    assert params.bcu.strategy == "proposed_plus" and params.plant.sensor_noise_seed == 7
    assert set(params.ecu_runs) == set(ECUS)


def test_node_parameters_is_the_view_in_the_mode_asked() -> None:
    scenario, _ = load("wet_asphalt_50_laden")
    flat = node_parameters(scenario, "no_abs", "realtime")
    assert flat == resolve(scenario, "no_abs", mode="realtime").ros()
    assert {flat[node]["mode"] for node in NODES} == {"realtime"}


def test_an_override_of_an_unknown_node_or_parameter_is_refused_by_name() -> None:
    scenario, _ = load("wet_asphalt_50_laden")
    with pytest.raises(ValueError, match="unknown node 'abs'"):
        resolve(scenario, "proposed", {"abs": {"x": 1}})
    with pytest.raises(ValueError, match=r"vehicle\.mass_kgs"):
        resolve(scenario, "proposed", {"plant": {"vehicle.mass_kgs": 1.0}})
