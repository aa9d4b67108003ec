"""The paper's linear 2-DOF lateral model (section 2) and its steady-state gains (section 4.1).

Variables follow the paper: ``dy`` (Delta y) is the lateral position of the path relative to the
vehicle, ``dphi`` (Delta phi) = phi_des - phi, ``y_dot`` the body lateral velocity and ``phi_dot``
the yaw rate. :mod:`fdwev_common.path_geometry` reports the opposite sign convention (vehicle
relative to path, REP-103), so ``dy = -lateral_deviation_m`` and ``dphi = -heading_error_rad``.

All cornering stiffnesses are positive axle values C_f, C_r [N/rad] from
:meth:`VehicleParams.axle_cornering_stiffness_npr`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fdwev_common.vehicle_params import VehicleParams

#: Below this speed the 2-DOF model (which divides by V_x) is evaluated at this speed instead.
MIN_MODEL_SPEED_MPS = 1.0


@dataclass(frozen=True)
class LinearBicycle:
    """Mass, yaw inertia, axle distances and axle cornering stiffnesses of the 2-DOF model."""

    mass_kg: float
    yaw_inertia_kgm2: float
    lf_m: float
    lr_m: float
    cf_npr: float
    cr_npr: float

    @classmethod
    def from_vehicle(cls, vehicle: VehicleParams) -> LinearBicycle:
        cf, cr = vehicle.axle_cornering_stiffness_npr()
        c = vehicle.chassis
        return cls(c.mass_kg, c.yaw_inertia_kgm2, c.cg_to_front_axle_m, c.cg_to_rear_axle_m, cf, cr)

    @property
    def wheelbase_m(self) -> float:
        return self.lf_m + self.lr_m

    def _steady_state_denominator(self, vx: float) -> float:
        """-C_f m V^2 l_f + C_r m V^2 l_r + C_f C_r L^2 (common to the section 4.1 gains)."""
        m, lf, lr, cf, cr = self.mass_kg, self.lf_m, self.lr_m, self.cf_npr, self.cr_npr
        return -cf * m * vx**2 * lf + cr * m * vx**2 * lr + cf * cr * (lf + lr) ** 2

    def yaw_rate_gain(self, vx: float) -> float:
        """Steady-state yaw rate per front wheel angle, G_{delta_f, phi_dot}(0, V_x) [1/s]."""
        vx = max(abs(vx), MIN_MODEL_SPEED_MPS)
        return self.cf_npr * self.cr_npr * self.wheelbase_m * vx / self._steady_state_denominator(vx)

    def curvature_to_front_angle_gain(self, vx: float) -> float:
        """G_{curvature, delta_f}(0, V_x) = delta_f / kappa [rad m] (section 4.1, last equation).

        Equals ``V_x / yaw_rate_gain(V_x)``: L plus the understeer term.
        """
        vx = max(abs(vx), MIN_MODEL_SPEED_MPS)
        return self._steady_state_denominator(vx) / (self.cf_npr * self.cr_npr * self.wheelbase_m)

    def lateral_velocity_gain(self, vx: float) -> float:
        """Steady-state body lateral velocity per front wheel angle, G_{delta_f, y_dot}(0, V_x) [m/s]."""
        vx = max(abs(vx), MIN_MODEL_SPEED_MPS)
        m, lf, lr, cf, cr = self.mass_kg, self.lf_m, self.lr_m, self.cf_npr, self.cr_npr
        return cf * vx * (-lf * m * vx**2 + cr * lr**2 + cr * lf * lr) / self._steady_state_denominator(vx)

    def slip_compensation_beta(self, vx: float) -> float:
        """beta = y_dot / (delta_f V_x): side-slip angle per front wheel angle (section 2).

        The paper prints G_{delta_f, y_dot} itself as beta; dividing by V_x is what makes
        ``beta * L_eff * delta_f`` a length, as its slip-compensation equation requires.
        """
        vx = max(abs(vx), MIN_MODEL_SPEED_MPS)
        return self.lateral_velocity_gain(vx) / vx

    def error_dynamics(self, vx: float) -> tuple[np.ndarray, np.ndarray]:
        """Continuous A (4x4), B (4x2) of the error model: x = [dy, y_dot, dphi, phi_dot],
        u = [delta_f, phi_dot_des] (section 2, state equation)."""
        vx = max(abs(vx), MIN_MODEL_SPEED_MPS)
        m, iz, lf, lr, cf, cr = (
            self.mass_kg, self.yaw_inertia_kgm2, self.lf_m, self.lr_m, self.cf_npr, self.cr_npr,
        )
        a = np.array(
            [
                [0.0, -1.0, vx, 0.0],
                [0.0, -(cf + cr) / (vx * m), 0.0, -vx - (cf * lf - cr * lr) / (vx * m)],
                [0.0, 0.0, 0.0, -1.0],
                [0.0, -(cf * lf - cr * lr) / (iz * vx), 0.0, -(cf * lf**2 + cr * lr**2) / (iz * vx)],
            ]
        )
        b = np.array([[0.0, 0.0], [cf / m, 0.0], [0.0, 1.0], [cf * lf / iz, 0.0]])
        return a, b

    def error_outputs(self, vx: float, preview_distance_m: float) -> tuple[np.ndarray, np.ndarray]:
        """C (4x4), D (4x2) for outputs [dy, dphi, y_L2slipcomp, phi_dot] (section 2, output eq.)."""
        vx = max(abs(vx), MIN_MODEL_SPEED_MPS)
        lp = preview_distance_m
        c = np.array(
            [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, lp, 0.0], [0.0, 0.0, 0.0, 1.0]]
        )
        d = np.zeros((4, 2))
        d[2, 0] = -lp * self.slip_compensation_beta(vx)
        d[2, 1] = lp**2 / (2.0 * vx)
        return c, d
