"""The QP builder keeps the front model's parts that depend on V_x, the rear ratio and L_eff
between ticks: every QP equals, bit for bit, the one a fresh builder builds, whichever of those
inputs repeat, and a later tick never changes an earlier tick's QP."""

from __future__ import annotations

import dataclasses

import numpy as np

from fdwev_common.lateral_model import LinearBicycle
from fdwev_common.vehicle_params import load_vehicle_params
from fdwev_control.mpc_config import MpcConfig
from fdwev_control.mpc_qp import CondensedQp, CondensedQpBuilder

SCALAR_FIELDS = ("groups", "constant", "slack_weight", "previous_steer_rad", "previous_rear_rad", "free_rear")
ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(CondensedQp) if f.name not in SCALAR_FIELDS)


def qp_arrays(qp: CondensedQp) -> dict[str, np.ndarray]:
    """Copies of the QP's arrays and scalars."""
    values = {name: np.array(getattr(qp, name), copy=True) for name in ARRAY_FIELDS}
    values["constant"] = np.array(qp.constant)
    return values


def assert_bitwise_equal(got: dict[str, np.ndarray], expected: dict[str, np.ndarray]) -> None:
    for name, value in expected.items():
        assert np.array_equal(got[name], value), name


def test_each_qp_equals_a_fresh_builders_whichever_model_inputs_repeat():
    config = MpcConfig()
    bicycle = LinearBicycle.from_vehicle(load_vehicle_params())
    builder = CondensedQpBuilder(bicycle, config)
    rng = np.random.default_rng(4)
    n_p = config.prediction_horizon
    # (V_x, L_eff, rear ratio): repeats of all three, of V_x and the ratio only, and changes of
    # each alone, including back to an earlier value.
    ticks = [
        (12.5, 6.0, 0.0), (12.5, 6.0, 0.0), (12.5, 6.5, 0.0), (12.5, 6.5, 0.0), (12.5001, 6.5, 0.0),
        (12.5001, 6.5, -0.2), (12.5001, 6.5, -0.2), (12.5, 6.0, 0.0), (-12.5, 6.0, 0.0), (0.5, 1.0, 0.1),
    ]
    built: list[tuple[CondensedQp, dict[str, np.ndarray]]] = []
    for vx, preview_m, rear_ratio in ticks:
        state = rng.normal(scale=[0.3, 0.5, 0.05, 0.2])
        demand = rng.normal(scale=0.3, size=n_p)
        previous = float(rng.normal(scale=0.05))
        args = (state, previous, vx, preview_m, demand)
        qp = builder.build(*args, rear_ratio=rear_ratio)
        fresh = CondensedQpBuilder(bicycle, config).build(*args, rear_ratio=rear_ratio)
        assert_bitwise_equal(qp_arrays(qp), qp_arrays(fresh))
        built.append((qp, qp_arrays(qp)))
    for qp, values in built:
        assert_bitwise_equal(qp_arrays(qp), values)
