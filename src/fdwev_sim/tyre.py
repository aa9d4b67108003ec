"""Pacejka Magic Formula tyre with load sensitivity and combined slip (MF 5.2 weighting functions).

Pure slip (Pacejka, *Tyre and Vehicle Dynamics*, 3rd ed., section 4.3.2, without shifts)::

    F_0 = D sin(C atan(B s - E (B s - atan(B s))))

with the peak ``D = mu F_z (1 + p_D dfz)``, ``dfz = F_z / F_z0 - 1`` (load sensitivity of the
friction), and the lateral stiffness factor derived from the MF 5.2 cornering stiffness
``B_y = K_y(F_z) / (C_y D_y)``, where ``K_y`` is
:func:`fdwev_common.vehicle_params.tyre_cornering_stiffness_npr`. The slope at zero slip angle is
therefore exactly the cornering stiffness of the controllers' linear 2-DOF model (paper, section 2),
for every road adhesion mu. The longitudinal ``B_x`` is a fixed shape value.

Combined slip (MF 5.2, section 4.3.2, shifts and ``E`` set to zero)::

    F_x = G_xa F_x0,  G_xa = cos(r_Cx1 atan(B_xa alpha)),  B_xa = r_Bx1 cos(atan(r_Bx2 kappa))
    F_y = G_yk F_y0,  G_yk = cos(r_Cy1 atan(B_yk kappa)),  B_yk = r_By1 cos(atan(r_By2 alpha))

Sign conventions: the slip ratio ``kappa`` is positive when driving; the slip angle ``alpha`` is
positive when the tyre produces a force to the left (wheel frame, REP-103). Slip angles are used
in radians where MF 5.2 uses tan(alpha); the two agree to 1% below 10 degrees.

The functions are written in the numpy subset that numba compiles: the plant's RK4 loop calls the
compiled versions; ``.py_func`` gives the plain-numpy original (used by the tests as a cross-check).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fdwev_common.vehicle_params import TyreParams

# Index of each coefficient in the packed coefficient vector (numba takes arrays, not dataclasses).
NOMINAL_LOAD = 0
P_KY1 = 1
P_KY2 = 2
C_Y = 3
E_Y = 4
B_X = 5
C_X = 6
E_X = 7
P_D = 8
R_BX1 = 9
R_BX2 = 10
R_CX1 = 11
R_BY1 = 12
R_BY2 = 13
R_CY1 = 14
N_COEFFS = 15

#: Loads below this are treated as a lifted wheel (no force) [N].
MIN_LOAD_N = 1.0


def pack_tyre_coefficients(tyre: TyreParams) -> np.ndarray:
    """The coefficient vector the compiled functions take, from the vehicle file's tyre section."""
    coeffs = np.empty(N_COEFFS)
    coeffs[NOMINAL_LOAD] = tyre.nominal_load_n
    coeffs[P_KY1] = tyre.cornering_stiffness_factor
    coeffs[P_KY2] = tyre.cornering_stiffness_load_factor
    coeffs[C_Y] = tyre.lateral_shape_factor
    coeffs[E_Y] = tyre.lateral_curvature_factor
    coeffs[B_X] = tyre.longitudinal_stiffness_factor
    coeffs[C_X] = tyre.longitudinal_shape_factor
    coeffs[E_X] = tyre.longitudinal_curvature_factor
    coeffs[P_D] = tyre.peak_load_sensitivity
    coeffs[R_BX1] = tyre.combined_x_rbx1
    coeffs[R_BX2] = tyre.combined_x_rbx2
    coeffs[R_CX1] = tyre.combined_x_rcx1
    coeffs[R_BY1] = tyre.combined_y_rby1
    coeffs[R_BY2] = tyre.combined_y_rby2
    coeffs[R_CY1] = tyre.combined_y_rcy1
    return coeffs


@njit(cache=True)
def _magic_formula(
    stiffness_x_slip: np.ndarray, shape: float, peak: np.ndarray, curvature: float
) -> np.ndarray:
    """D sin(C atan(B s - E (B s - atan(B s)))) with ``stiffness_x_slip`` = B s."""
    return peak * np.sin(
        shape * np.arctan(stiffness_x_slip - curvature * (stiffness_x_slip - np.arctan(stiffness_x_slip)))
    )


@njit(cache=True)
def _cos_c_atan(shape: float, z: np.ndarray) -> np.ndarray:
    """cos(C atan(z)); for C = 1 the identity 1 / sqrt(1 + z^2) (the hot path: cheaper)."""
    if shape == 1.0:
        return 1.0 / np.sqrt(1.0 + z * z)
    return np.cos(shape * np.arctan(z))


@njit(cache=True)
def peak_force_n(normal_load_n: np.ndarray, mu: float, coeffs: np.ndarray) -> np.ndarray:
    """D = mu F_z (1 + p_D dfz): the pure-slip peak force with load sensitivity [N]."""
    load = np.maximum(normal_load_n, MIN_LOAD_N)
    dfz = load / coeffs[NOMINAL_LOAD] - 1.0
    return mu * load * (1.0 + coeffs[P_D] * dfz)


@njit(cache=True)
def cornering_stiffness_npr(normal_load_n: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    """K_y = pKy1 F_z0 sin(2 atan(F_z / (pKy2 F_z0))) [N/rad], the vehicle_params formula, vectorised."""
    fz0 = coeffs[NOMINAL_LOAD]
    ratio = np.maximum(normal_load_n, MIN_LOAD_N) * (1.0 / (coeffs[P_KY2] * fz0))
    # sin(2 atan(u)) = 2 u / (1 + u^2): the same value without two transcendental calls.
    return (2.0 * coeffs[P_KY1] * fz0) * ratio / (1.0 + ratio * ratio)


@njit(cache=True)
def tyre_forces(
    normal_load_n: np.ndarray,
    slip_ratio: np.ndarray,
    slip_angle_rad: np.ndarray,
    mu: float,
    coeffs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Longitudinal and lateral tyre force [N] (wheel frame) under combined slip, per wheel.

    All arrays have one entry per wheel; a wheel with no load produces no force.
    """
    # A lifted wheel (no load) gets a zero peak force and so produces no force.
    peak = np.where(normal_load_n > MIN_LOAD_N, peak_force_n(normal_load_n, mu, coeffs), 0.0)
    fx_pure = _magic_formula(coeffs[B_X] * slip_ratio, coeffs[C_X], peak, coeffs[E_X])
    # B_y = K_y / (C_y D_y); the peak is never below mu MIN_LOAD_N (1 - |p_D|) where it divides.
    lateral_stiffness = cornering_stiffness_npr(normal_load_n, coeffs) / (
        coeffs[C_Y] * np.maximum(peak, mu * MIN_LOAD_N)
    )
    fy_pure = _magic_formula(lateral_stiffness * slip_angle_rad, coeffs[C_Y], peak, coeffs[E_Y])

    b_xa = coeffs[R_BX1] * _cos_c_atan(1.0, coeffs[R_BX2] * slip_ratio)
    g_xa = _cos_c_atan(coeffs[R_CX1], b_xa * slip_angle_rad)
    b_yk = coeffs[R_BY1] * _cos_c_atan(1.0, coeffs[R_BY2] * slip_angle_rad)
    g_yk = _cos_c_atan(coeffs[R_CY1], b_yk * slip_ratio)
    return g_xa * fx_pure, g_yk * fy_pure


class MagicFormulaTyre:
    """Convenience wrapper: the tyre of a vehicle file, evaluated on numpy arrays."""

    def __init__(self, tyre: TyreParams) -> None:
        self.params = tyre
        self.coeffs = pack_tyre_coefficients(tyre)

    def forces(
        self,
        normal_load_n: np.ndarray | float,
        slip_ratio: np.ndarray | float,
        slip_angle_rad: np.ndarray | float,
        mu: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """F_x, F_y [N] for broadcastable inputs (converted to 1-D float arrays)."""
        fz, kappa, alpha = np.broadcast_arrays(
            np.atleast_1d(np.asarray(normal_load_n, dtype=float)),
            np.atleast_1d(np.asarray(slip_ratio, dtype=float)),
            np.atleast_1d(np.asarray(slip_angle_rad, dtype=float)),
        )
        return tyre_forces(
            np.ascontiguousarray(fz).ravel(),
            np.ascontiguousarray(kappa).ravel(),
            np.ascontiguousarray(alpha).ravel(),
            float(mu),
            self.coeffs,
        )

    def peak_force_n(self, normal_load_n: np.ndarray | float, mu: float) -> np.ndarray:
        return peak_force_n(np.atleast_1d(np.asarray(normal_load_n, dtype=float)), float(mu), self.coeffs)
