"""Warm the numba cache on disk (``cache=True`` functions) so no node compiles during a run.

``scripts/setup`` runs this once: every built-in controller (CC; MPC in front steering and with
free rear steering in ``four_wheel``) tracks a straight path for a moment in the linear closed
loop, the plant takes one step and the sim's collision check looks at it, which compiles each
numba function for the argument types a run uses and writes it to numba's cache (beside the
sources, or ``NUMBA_CACHE_DIR``). A live switch to the MPC after setup then loads the cache
instead of compiling on the tracker's build thread.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from fdwev_common.footprint import VehicleFootprint
from fdwev_common.lateral_model import AxleSteering
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.scenario import CircleObstacle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.cc_controller import CcTracker
from fdwev_control.linear_closed_loop import simulate
from fdwev_control.mpc_controller import MpcConfig, MpcTracker
from fdwev_control.tracking import PathTracker
from fdwev_sim.collision import CollisionMonitor
from fdwev_sim.plant import FourWheelPlant
from fdwev_sim.plant_interface import N_WHEELS, WheelCommandValues

WARMUP_SPEED_MPS = 5.0
WARMUP_DURATION_S = 0.2


def warm_trackers() -> list[str]:
    """Step every built-in controller; the names of the variants warmed."""
    vehicle = load_vehicle_params()
    x = np.linspace(0.0, 50.0, 101)
    path = ReferencePath(x, np.zeros_like(x), speed=np.full(x.size, WARMUP_SPEED_MPS))
    # The delays as the tracker node fills them from the vehicle file: the delay prediction runs.
    delays = {"sensing_delay_s": vehicle.sensing.delay_s,
              "actuator_delay_s": vehicle.steering_actuator.time_constant_s}
    free_rear = MpcTracker(vehicle, MpcConfig(rear_steering="free", **delays))
    free_rear.set_steering(AxleSteering("four_wheel", -1.0, 0.5))
    variants: dict[str, PathTracker] = {
        "cc": CcTracker(vehicle),
        "mpc": MpcTracker(vehicle, MpcConfig(**delays)),
        "mpc (free rear steering)": free_rear,
    }
    for tracker in variants.values():
        simulate(tracker, path, vehicle, WARMUP_SPEED_MPS, WARMUP_DURATION_S, initial_offset_m=0.2)
    plant = FourWheelPlant(vehicle, initial_speed_mps=WARMUP_SPEED_MPS)
    history = plant.step(WheelCommandValues(np.zeros(N_WHEELS), np.zeros(N_WHEELS)), 0.02)
    # The sim's collision check: its bound on the obstacles that may come near is compiled too.
    obstacle = CircleObstacle("warm-up", 10.0, 0.0, 1.0)
    monitor = CollisionMonitor(VehicleFootprint.from_vehicle(vehicle), (obstacle,))
    monitor.check(plant.poses(history))
    return [*variants, "plant", "collision check"]


def main() -> int:
    start = time.monotonic()
    warmed = warm_trackers()
    print(f"setup: numba cache warm ({', '.join(warmed)}; {time.monotonic() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
