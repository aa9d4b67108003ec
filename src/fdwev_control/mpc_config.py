"""Tunables of the MPC tracking controller (paper, section 4.2 and the section-5 settings).

:class:`MpcConfig` holds the paper's values as defaults, each field declared once with its
description, unit and range (:mod:`fdwev_common.param_schema`): the tracker node's ``mpc.<field>``
parameters and the check of a config built in code come from it. Re-exported by
:mod:`fdwev_control.mpc_controller`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fdwev_common.lateral_model import MIN_MODEL_SPEED_MPS
from fdwev_common.param_schema import check_config, from_model, tunable
from fdwev_common.vehicle_params import GRAVITY_MPS2, VehicleParams

#: Values of ``MpcConfig.rear_steering``.
REAR_STEERING_CHOICES = ("scheduled", "free")


@dataclass(frozen=True)
class MpcConfig:
    """The MPC's tunables; defaults are the paper's values (sections 4.2 and 5)."""

    sample_time_s: float = tunable(0.05, "MPC model sample period T", "s", min=0.005, max=0.5)
    prediction_horizon: int = tunable(25, "prediction horizon N_p", "steps", min=1, max=200)
    control_horizon: int = tunable(10, "control horizon N_c, at most N_p", "steps", min=1, max=100)
    # Q = diag(2000, 1000, 1000, 1000) on [dy, dphi, y_L2slipcomp, phi_dot].
    weight_lateral_deviation: float = tunable(
        2000.0, "Q weight on the lateral deviation dy", "1/m^2", min=0.0, max=1.0e9
    )
    weight_heading_error: float = tunable(
        1000.0, "Q weight on the heading error dphi", "1/rad^2", min=0.0, max=1.0e9
    )
    weight_preview_deviation: float = tunable(
        1000.0, "Q weight on the preview deviation y_L2slipcomp", "1/m^2", min=0.0, max=1.0e9
    )
    weight_yaw_rate: float = tunable(
        1000.0, "Q weight on the yaw-rate error", "s^2/rad^2", min=0.0, max=1.0e9
    )
    weight_input_change: float = tunable(
        1.5e5, "R weight on front wheel angle changes dU", "1/rad^2", min=1.0e-3, max=1.0e12
    )
    weight_input: float = tunable(
        0.0, "R_u weight on the front wheel angle U (in the paper's objective, no value given: off)",
        "1/rad^2", min=0.0, max=1.0e12,
    )
    slack_weight: float = tunable(
        1000.0, "weight rho of the lateral-deviation slack, rho * eps^2 (the paper's slack factor)", "1/m^2",
        min=1.0e-3, max=1.0e12,
    )
    max_front_wheel_angle_rad: float = tunable(
        math.radians(20.0), "front wheel angle bound (paper's simulations 20 deg; mechanical limit 25 deg)",
        "rad", min=1.0e-3, max=math.radians(25.0),
    )
    max_front_wheel_angle_change_rad: float = tunable(
        math.radians(0.47), "front wheel angle change bound per sample_time_s", "rad",
        min=1.0e-6, max=math.radians(25.0),
    )
    max_lateral_deviation_m: float = tunable(
        0.5, "soft bound on the predicted lateral deviation |dy|", "m", min=0.0, max=10.0
    )
    lateral_acceleration_factor: float = tunable(
        0.85, "yaw-rate bound |phi_dot| <= factor * mu * g / V_x", min=0.01, max=1.0
    )
    road_adhesion_mu: float = from_model(
        "road_adhesion_mu", 0.85, "road adhesion mu of the yaw-rate bound", min=0.05, max=1.5
    )
    max_front_slip_angle_rad: float = tunable(
        math.radians(2.5), "front tyre slip angle bound", "rad", min=1.0e-4, max=math.radians(15.0)
    )
    # Delay compensation (not in the paper, whose co-simulation had none to compensate): the
    # state is predicted over the sum of both before the QP (mpc_controller).
    sensing_delay_s: float = from_model(
        "sensing.delay_s", 0.0, "age of the measured state, compensated by predicting the state forward",
        "s", min=0.0, max=0.5,
    )
    actuator_delay_s: float = from_model(
        "steering_actuator.time_constant_s", 0.0,
        "delay of a command at the wheels (the steering actuator's lag, taken as a dead time)", "s",
        min=0.0, max=0.5,
    )
    solver_max_iterations: int = tunable(4000, "OSQP iteration cap per solve", min=10, max=100000)
    solver_time_limit_s: float = tunable(
        0.0, "OSQP wall-clock limit per solve; 0 = none (deterministic)", "s", min=0.0, max=1.0
    )
    solver_eps_abs: float = tunable(
        1.0e-5, "OSQP absolute tolerance (objective scaled by 1/R)", min=1.0e-12, max=1.0e-2
    )
    solver_eps_rel: float = tunable(1.0e-6, "OSQP relative tolerance", min=1.0e-12, max=1.0e-2)
    # The rear axle (not in the paper): "scheduled" follows the steering mode (0 in front mode,
    # q(V) delta_f in four_wheel); "free" makes delta_r a second decision variable (needs the
    # chassis in four_wheel mode), with the bounds and weights below.
    rear_steering: str = tunable(
        "scheduled", "rear axle: scheduled by the steering mode, or free (a decision variable; needs "
        "steering_mode four_wheel)", choices=REAR_STEERING_CHOICES,
    )
    max_rear_wheel_angle_rad: float = tunable(
        math.radians(10.0), "free rear steering: rear wheel angle bound", "rad",
        min=1.0e-3, max=math.radians(25.0),
    )
    max_rear_wheel_angle_change_rad: float = tunable(
        math.radians(0.47), "free rear steering: rear wheel angle change bound per sample_time_s", "rad",
        min=1.0e-6, max=math.radians(25.0),
    )
    weight_rear_input_change: float = tunable(
        1.5e5, "free rear steering: R weight on rear angle changes", "1/rad^2", min=1.0e-3, max=1.0e12
    )
    # Reference 0: beta = v_y / V_x.
    weight_side_slip: float = tunable(
        1.0e5, "free rear steering: Q weight on the body side-slip", "1/rad^2", min=0.0, max=1.0e9
    )
    max_rear_slip_angle_rad: float = tunable(
        math.radians(2.5), "free rear steering: rear tyre slip angle bound", "rad",
        min=1.0e-4, max=math.radians(15.0),
    )

    def vehicle_problem(self, vehicle: VehicleParams) -> str:
        """Why this config cannot steer ``vehicle``; "" if it can."""
        mechanical = vehicle.steering_actuator.angle_limit_rad
        if self.max_front_wheel_angle_rad > mechanical:
            return (
                f"MpcConfig.max_front_wheel_angle_rad ({self.max_front_wheel_angle_rad:.4f} rad) "
                f"exceeds the steering actuator's angle_limit_rad ({mechanical:.4f} rad)"
            )
        return ""

    def steering_problem(self, steering_mode: str) -> str:
        """Why this config cannot track in ``steering_mode``; "" if it can (checked before a
        build, which is slow)."""
        if self.rear_steering == "free" and steering_mode != "four_wheel":
            return (
                "mpc.rear_steering 'free' commands the rear axle: it needs steering_mode 'four_wheel', "
                f"got '{steering_mode}'"
            )
        return ""

    def __post_init__(self) -> None:
        check_config(self)
        if self.control_horizon > self.prediction_horizon:
            raise ValueError(
                f"MpcConfig.control_horizon ({self.control_horizon}) must not exceed "
                f"prediction_horizon ({self.prediction_horizon})"
            )

    @property
    def output_weights(self) -> np.ndarray:
        """The diagonal of Q."""
        return np.array(
            [self.weight_lateral_deviation, self.weight_heading_error,
             self.weight_preview_deviation, self.weight_yaw_rate]
        )

    def yaw_rate_limit_radps(self, vx_mps: float) -> float:
        """factor * mu * g / V_x: the paper's lateral-acceleration bound as a yaw-rate bound."""
        speed = max(abs(vx_mps), MIN_MODEL_SPEED_MPS)
        return self.lateral_acceleration_factor * self.road_adhesion_mu * GRAVITY_MPS2 / speed

