"""After the setup's warm-up, building and stepping the MPC (a live switch) compiles nothing:
every numba function loads from the cache on disk."""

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


def test_a_cold_mpc_build_after_the_warm_up_loads_every_function_from_the_cache(tmp_path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    warm = subprocess.run([sys.executable, "-m", "fdwev_tools.jit_warmup"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert warm.returncode == 0, warm.stderr
    swap = subprocess.run([sys.executable, "-c", SWAP], env=env, capture_output=True, text=True, timeout=300)
    assert swap.returncode == 0, swap.stderr
    counts = json.loads(swap.stdout.strip().splitlines()[-1])
    used = {name: c for name, c in counts.items() if c != [0, 0]}
    assert "fdwev_control.mpc_qp._front_tick" in used, used
    assert all(misses == 0 for _hits, misses in used.values()), f"compiled during the switch: {used}"
