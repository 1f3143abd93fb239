"""ROS 2 launch file: the four nodes of the ebus-abs graph, started as `ebus launch` starts them.

On a ROS 2 Jazzy install with the workspace built (``cd ebus_abs_ws && colcon build``, then
``source install/setup.bash``):

    ros2 launch ebus_abs_ws/launch/ebus_graph.launch.py scenario:=wet_asphalt_50_laden
        [strategy:=proposed] [mode:=realtime|lockstep] [expect_recorders:=0]

Each node (plant, bcu, mcu, vcu; package ebus_<node>, executable <node>_node) gets its shipped
parameter file from ebus_abs_ws/params (plant_<load>.yaml by the scenario's load) and then what
the scenario and run set (initial speed, road, driver, faults, strategy, mode, the graph
start-up), exactly the parameters `ebus launch` writes for its node processes; no remappings
(the nodes use the topic table's relative names, so a namespace works). The plant ends the
launch when its run is over. ``expect_recorders``: recorders started first (``ros2 bag record``,
`ebus record`, `ebus live`) the nodes wait for before they publish, like
``ebus launch --wait-recorders``.

Not run on the machine this was written on (no ``ros2`` CLI there): a test checks the node
names, packages, executables and parameters against the packages and against `ebus launch`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

WS = Path(__file__).resolve().parents[1]  # ebus_abs_ws: params/ and scenarios/
#: (node name, package, executable), in `ebus launch`'s start order (ECUs before the plant).
NODES = (
    ("bcu", "ebus_bcu", "bcu_node"),
    ("mcu", "ebus_mcu", "mcu_node"),
    ("vcu", "ebus_vcu", "vcu_node"),
    ("plant", "ebus_plant", "plant_node"),
)


def node_entries(
    scenario: str, strategy: str = "", mode: str = "realtime", expect_recorders: int = 0
) -> list[dict[str, Any]]:
    """What each node is started with: name, package, executable, parameters (the shipped file,
    then a dict of what the run sets on top of it), remappings."""
    os.environ.setdefault("EBUS_WS", str(WS))
    from ebus_msgs_py.params import read_params_file
    from ebus_sim.config.parameters import param_files
    from ebus_sim.config.scenario import load
    from ebus_sim.engines.graph import graph_parameters

    sc, _ = load(scenario)
    params = graph_parameters(sc, strategy or sc.strategy, mode, None, int(expect_recorders))
    files = param_files(sc)
    entries = []
    for name, package, executable in NODES:
        shipped = read_params_file(files[name], name)
        run = {k: v for k, v in params[name].items() if k not in shipped or shipped[k] != v}
        entries.append(
            {
                "name": name,
                "package": package,
                "executable": executable,
                "parameters": [str(files[name]), run],
                "remappings": [],
            }
        )
    return entries


def _launch_nodes(context, *args, **kwargs):
    from launch.actions import Shutdown
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    actions = []
    for e in node_entries(
        arg("scenario"), arg("strategy"), arg("mode"), int(arg("expect_recorders"))
    ):
        actions.append(
            Node(
                package=e["package"],
                executable=e["executable"],
                name=e["name"],
                parameters=e["parameters"],
                remappings=e["remappings"],
                output="screen",
                on_exit=Shutdown(reason="the plant's run is over")
                if e["name"] == "plant"
                else None,
            )
        )
    return actions


def generate_launch_description():
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "scenario",
                default_value="wet_asphalt_50_laden",
                description="scenario file or name shipped in ebus_abs_ws/scenarios",
            ),
            DeclareLaunchArgument(
                "strategy", default_value="", description="BCU strategy (default: the scenario's)"
            ),
            DeclareLaunchArgument(
                "mode", default_value="realtime", choices=["realtime", "lockstep"]
            ),
            DeclareLaunchArgument(
                "expect_recorders",
                default_value="0",
                description="recorders started first that the nodes wait for",
            ),
            OpaqueFunction(function=_launch_nodes),
        ]
    )
