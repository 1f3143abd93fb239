"""Benchmark one plant step (all models, 1 kHz): microseconds per step, median of repeats.

Usage: .venv/bin/python scripts/bench_plant.py [--steps N] [--repeats R] [--load laden|unladen]

The bus brakes from 50 km/h on split mu with the valves cycling and the motor commanded, so
every branch of the step (tyres on two surfaces, all three valve states, motor envelope,
battery) is exercised. A measurement, not a test: it prints, it does not assert.
"""

from __future__ import annotations

import argparse
import statistics
import time

from ebus_plant.driver import Driver
from ebus_plant.params import default_params_path, load_plant_params
from ebus_plant.plant import PlantInputs, initial_state, step
from ebus_plant.road import road_from_spec

DT_S = 0.001

SPLIT = {"split": {"left": "dry_asphalt", "right": "wet_asphalt"}}
UNIFORM = {"surface": "wet_asphalt"}


def bench(
    steps: int,
    repeats: int,
    load: str,
    road_spec: dict = SPLIT,
    with_driver: bool = False,
    clock=time.process_time,
) -> list[float]:
    """us per step for each repeat. with_driver: add Driver.command (lane_keep) per step.

    The default clock is this process's CPU time: on a shared 2-core machine other processes'
    load inflates wall-clock figures (main() prints both).
    """
    params = load_plant_params(default_params_path(load))
    road = road_from_spec(road_spec)
    driver = Driver({"brake_at_s": 0.0, "pedal": 1.0, "pedal_rise_s": 0.1, "steering": "lane_keep"})
    # a fixed cycle of inputs: inflate, hold, exhaust per wheel, regen then drive torque
    cycle = [
        PlantInputs((1, 1, 1, 1), -800.0, 1.0, 0.0),
        PlantInputs((0, 1, -1, 0), -400.0, 1.0, 0.01),
        PlantInputs((-1, 0, 1, -1), 300.0, 1.0, 0.02),
    ]
    per_step_us = []
    for _ in range(repeats):
        s = initial_state(params, 50.0 / 3.6, 0.7)
        t0 = clock()
        if with_driver:
            for k in range(steps):
                cmd = driver.command(s.t_s, s, params)
                u = cycle[(k // 20) % 3]
                u = PlantInputs(u.valve_cmd, u.motor_torque_cmd_nm, cmd.pedal, cmd.steer_rad)
                s = step(s, u, params, road, DT_S)
        else:
            for k in range(steps):
                s = step(s, cycle[(k // 20) % 3], params, road, DT_S)
        per_step_us.append((clock() - t0) / steps * 1e6)
    return per_step_us


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--load", default="laden", choices=("laden", "unladen"))
    args = ap.parse_args()
    cases = (
        ("plant step, split-mu road", SPLIT, False),
        ("plant step, uniform road", UNIFORM, False),
        ("plant step + lane_keep driver, split-mu", SPLIT, True),
    )
    for label, spec, drv in cases:
        cpu = bench(args.steps, args.repeats, args.load, spec, drv)
        wall = bench(args.steps, args.repeats, args.load, spec, drv, clock=time.perf_counter)
        med = statistics.median(cpu)
        print(
            f"{label}: {med:.1f} us/step CPU (median of {args.repeats} x {args.steps} steps, "
            f"min {min(cpu):.1f}, max {max(cpu):.1f}); wall clock {statistics.median(wall):.1f} "
            f"us/step; real-time factor at 1 kHz: {1000.0 / med:.1f}"
        )


if __name__ == "__main__":
    main()
