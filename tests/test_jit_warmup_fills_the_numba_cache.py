"""After the setup's warm-up, building and stepping the MPC (a live switch) and the sim's first
step (plant and collision check) compile nothing: every numba function loads from the cache on
disk."""

from __future__ import annotations

import json
import os
import subprocess
import sys

SWAP = """
import json
import numpy as np
from numba.core.registry import CPUDispatcher
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control import mpc_model, mpc_qp
from fdwev_control.linear_closed_loop import simulate
from fdwev_control.mpc_controller import MpcTracker
vehicle = load_vehicle_params()
x = np.linspace(0.0, 50.0, 101)
path = ReferencePath(x, np.zeros_like(x), speed=np.full(x.size, 5.0))
simulate(MpcTracker(vehicle), path, vehicle, 5.0, 0.1, initial_offset_m=0.2)
stats = {f'{m.__name__}.{n}': f.stats for m in (mpc_model, mpc_qp) for n, f in vars(m).items()
         if isinstance(f, CPUDispatcher)}
print(json.dumps({n: [sum(s.cache_hits.values()), sum(s.cache_misses.values())] for n, s in stats.items()}))
"""

SIM_STEP = """
import json
import numpy as np
from numba.core.registry import CPUDispatcher
from fdwev_common.footprint import VehicleFootprint
from fdwev_common.scenario import CircleObstacle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_sim import collision, plant as plant_module
from fdwev_sim.plant_interface import N_WHEELS, WheelCommandValues
vehicle = load_vehicle_params()
plant = plant_module.FourWheelPlant(vehicle, initial_speed_mps=3.0)
history = plant.step(WheelCommandValues(np.full(N_WHEELS, 0.05), np.full(N_WHEELS, 20.0)), 0.02)
obstacles = (CircleObstacle("near", 2.0, 1.0, 0.5), CircleObstacle("far", 90.0, 0.0, 1.0))
monitor = collision.CollisionMonitor(VehicleFootprint.from_vehicle(vehicle), obstacles)
monitor.check(plant.poses(history))
stats = {f'{m.__name__}.{n}': f.stats for m in (collision, plant_module) for n, f in vars(m).items()
         if isinstance(f, CPUDispatcher)}
print(json.dumps({n: [sum(s.cache_hits.values()), sum(s.cache_misses.values())] for n, s in stats.items()}))
"""


def _warm_cache(tmp_path) -> dict[str, str]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    warm = subprocess.run([sys.executable, "-m", "fdwev_tools.jit_warmup"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr
    return env


def _cache_use(script: str, env: dict[str, str]) -> dict[str, list[int]]:
    """Cache hits and misses of every numba function the script used."""
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    counts = json.loads(done.stdout.strip().splitlines()[-1])
    return {name: c for name, c in counts.items() if c != [0, 0]}


def test_a_cold_mpc_build_after_the_warm_up_loads_every_function_from_the_cache(tmp_path) -> None:
    used = _cache_use(SWAP, _warm_cache(tmp_path))
    assert "fdwev_control.mpc_qp._front_tick" in used, used
    assert all(misses == 0 for _hits, misses in used.values()), f"compiled during the switch: {used}"


def test_the_sims_first_step_after_the_warm_up_loads_the_plant_and_collision_functions(tmp_path) -> None:
    used = _cache_use(SIM_STEP, _warm_cache(tmp_path))
    assert "fdwev_sim.collision.obstacles_within" in used, used
    assert any(name.startswith("fdwev_sim.plant.") for name in used), used
    assert all(misses == 0 for _hits, misses in used.values()), f"compiled in the sim's first step: {used}"
