"""The MPC's prediction model: the paper's section-2 error model, discretised, rolled out.

States ``x = [dy, y_dot, dphi, phi_dot]``, inputs ``u = [delta_f, phi_dot_des]`` and the weighted
outputs ``[dy, dphi, y_L2slipcomp, phi_dot]`` come from
:class:`fdwev_common.lateral_model.LinearBicycle` (its A, B, C, D); a fifth output, the front
tyre slip angle ``alpha_f = delta_f - (y_dot + l_f phi_dot) / V_x``, exists for the slip-angle
constraint only. Discretisation is exact for a zero-order-hold input.

Speed: the model is rebuilt and discretised on every tick (twice with delay compensation: at T
and at the compensation's substep), so the matrix exponential is computed here
(:func:`matrix_exponential`: the scaling-and-squaring Pade algorithm scipy also uses, compiled
with numba as plain loops) rather than by ``scipy.linalg.expm``: on the 2-core test machine
under load, scipy's call, which goes through scipy's own multi-threaded OpenBLAS, now and then
stalled for several control ticks' worth of budget, and even unloaded it is slower than the
compiled loops (which spawn no threads).
Roll-outs use repeated doubling of products instead of loops over steps (:func:`power_columns`).
The front model's prediction is split by what each part depends on, each part one compiled
kernel: ZOH and the input columns' roll-out on V_x (:func:`fill_front_model_inputs`), C, D and
S on V_x and L_eff (:func:`fill_front_input_response`), the state's roll-out, the free response
and the references on the tick (:func:`fill_front_free_response`), so that a tick
at the last tick's V_x or L_eff reuses the parts before (products of each column alone, hence the
same bits); :func:`_predict_outputs` is the whole prediction for a given discrete model. The
yaw-rate preview and the delay prediction up to its final contraction are compiled calls too:
many small numpy calls each cost more in overhead than in arithmetic. Its matrix products
(:func:`blas_order_matmul`) compute every element as the fused multiply-add chain over k that
OpenBLAS's dgemm kernels with FMA compute (what numpy's ``@`` calls for these matrices), and the
element-wise steps follow the numpy expressions' order, so where numpy's BLAS computes that way
(x86-64 with FMA) the results are bit for bit those of the numpy expressions, and elsewhere
within rounding.

Free rear steering (``MpcConfig.rear_steering = "free"``, :func:`build_free_rear_error_model`):
the rear axle's angle delta_r is a second input with its own column (b_rear, d_rear), and two
outputs join: the body side-slip ``beta = y_dot / V_x`` (weighted) and the rear tyre slip angle
``alpha_r = delta_r - (y_dot - l_r phi_dot) / V_x`` (constrained). The slip-compensated preview
deviation subtracts the steady side-slip of both angles, ``L_eff (beta_f delta_f + (1 - beta_f)
delta_r)`` (lateral_model's steady state).

Output timing: ``z(k+i) = C x(k+i) + D u(k+i-1)`` for i = 1..Np, i.e. the feedthrough uses the
input held over the interval that ends at sample k+i (the left limit of the held input), so the
slip angle at k+i is the tyre's slip angle at that instant. The wheel angle is held after the
control horizon: ``u(k+j) = u(k+Nc-1)`` for j >= Nc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from llvmlite import ir as llvm_ir
from numba import njit, types
from numba.extending import intrinsic

from fdwev_common.lateral_model import MIN_MODEL_SPEED_MPS, LinearBicycle
from fdwev_common.path_geometry import ReferencePath

#: Predicted outputs: the paper's four weighted outputs, then the slip angle (constraint only);
#: with free rear steering also the body side-slip (weighted) and the rear slip angle.
OUTPUT_NAMES = (
    "lateral_deviation", "heading_error", "preview_deviation", "yaw_rate", "front_slip_angle",
    "body_side_slip", "rear_slip_angle",
)
NUM_WEIGHTED_OUTPUTS = 4
LATERAL_DEVIATION, HEADING_ERROR, PREVIEW_DEVIATION, YAW_RATE, FRONT_SLIP_ANGLE = range(5)
BODY_SIDE_SLIP, REAR_SLIP_ANGLE = 5, 6
#: The weighted outputs with free rear steering (the paper's four and the body side-slip).
FREE_REAR_WEIGHTED_OUTPUTS = (LATERAL_DEVIATION, HEADING_ERROR, PREVIEW_DEVIATION, YAW_RATE, BODY_SIDE_SLIP)


@dataclass(frozen=True)
class DiscreteErrorModel:
    """The section-2 error model at one V_x and L_eff, discretised (ZOH) at T.

    ``x(k+1) = ad x(k) + b_steer delta_f(k) + b_demand phi_dot_des(k)``,
    ``z = c x + d_steer delta_f + d_demand phi_dot_des`` for the five :data:`OUTPUT_NAMES`.
    """

    vx_mps: float
    preview_distance_m: float
    sample_time_s: float
    ad: np.ndarray
    b_steer: np.ndarray
    b_demand: np.ndarray
    c: np.ndarray
    d_steer: np.ndarray
    d_demand: np.ndarray
    #: Free rear steering: the rear angle's input column and feedthrough (None: no such input).
    b_rear: np.ndarray | None = None
    d_rear: np.ndarray | None = None


def model_speed_mps(vx_mps: float) -> float:
    """The speed the 2-DOF model is evaluated at (it divides by V_x), as LinearBicycle does."""
    return max(abs(vx_mps), MIN_MODEL_SPEED_MPS)


#: Pade(13) coefficients b_0..b_13 of exp(x) (Higham 2005, "The scaling and squaring method
#: for the matrix exponential revisited", the algorithm scipy.linalg.expm uses) and the 1-norm
#: up to which the degree-13 approximant is accurate to double precision without scaling.
_PADE13 = np.array([
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
    129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
    40840800.0, 960960.0, 16380.0, 182.0, 1.0,
])
_PADE13_THETA = 5.371920351148152


@njit(cache=True)
def _matmul(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """x @ y for small square matrices (loops: no BLAS call, no threads)."""
    n = x.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            xik = x[i, k]
            if xik != 0.0:
                for j in range(n):
                    out[i, j] += xik * y[k, j]
    return out


@njit(cache=True)
def _solve(lhs: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """lhs^-1 rhs by Gaussian elimination with partial pivoting (small square matrices)."""
    n = lhs.shape[0]
    a = lhs.copy()
    x = rhs.copy()
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(a[row, col]) > abs(a[pivot, col]):
                pivot = row
        if pivot != col:
            for j in range(n):
                a[col, j], a[pivot, j] = a[pivot, j], a[col, j]
                x[col, j], x[pivot, j] = x[pivot, j], x[col, j]
        for row in range(col + 1, n):
            factor = a[row, col] / a[col, col]
            if factor != 0.0:
                for j in range(col, n):
                    a[row, j] -= factor * a[col, j]
                for j in range(n):
                    x[row, j] -= factor * x[col, j]
    for col in range(n - 1, -1, -1):
        for j in range(n):
            x[col, j] /= a[col, col]
        for row in range(col):
            factor = a[row, col]
            if factor != 0.0:
                for j in range(n):
                    x[row, j] -= factor * x[col, j]
    return x


@njit(cache=True)
def matrix_exponential(matrix: np.ndarray) -> np.ndarray:
    """exp(matrix) of a small square matrix: degree-13 Pade approximant with scaling and
    squaring (Higham 2005), i.e. ``scipy.linalg.expm``'s method at its highest degree, compiled
    (agrees with scipy to a few ulps; see the module docstring for why not scipy)."""
    n = matrix.shape[0]
    norm = 0.0
    for j in range(n):
        column = 0.0
        for i in range(n):
            column += abs(matrix[i, j])
        norm = max(norm, column)
    squarings = 0
    if norm > _PADE13_THETA:
        squarings = math.ceil(math.log2(norm / _PADE13_THETA))
    a = matrix * 0.5**squarings
    a2 = _matmul(a, a)
    a4 = _matmul(a2, a2)
    a6 = _matmul(a2, a4)
    b = _PADE13
    u_inner = b[13] * a6 + b[11] * a4 + b[9] * a2
    v_inner = b[12] * a6 + b[10] * a4 + b[8] * a2
    u_outer = _matmul(a6, u_inner) + b[7] * a6 + b[5] * a4 + b[3] * a2
    v = _matmul(a6, v_inner) + b[6] * a6 + b[4] * a4 + b[2] * a2
    for i in range(n):
        u_outer[i, i] += b[1]
        v[i, i] += b[0]
    u = _matmul(a, u_outer)
    result = _solve(v - u, v + u)
    for _ in range(squarings):
        result = _matmul(result, result)
    return result


@njit(cache=True)
def _zoh_exponential(a: np.ndarray, b: np.ndarray, sample_time_s: float) -> np.ndarray:
    """``expm([[A, B], [0, 0]] T)`` (one compiled call: the augmented matrix and its exponential)."""
    n, m = b.shape
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n] = a * sample_time_s
    augmented[:n, n:] = b * sample_time_s
    return matrix_exponential(augmented)


def discretise_zoh(a: np.ndarray, b: np.ndarray, sample_time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation: ``expm([[A, B], [0, 0]] T) = [[Ad, Bd], [0, I]]``."""
    n = a.shape[0]
    phi = _zoh_exponential(a, b, sample_time_s)
    return phi[:n, :n], phi[:n, n:]


def power_columns(ad: np.ndarray, columns: np.ndarray, count: int) -> np.ndarray:
    """``Ad^n columns`` for n = 0..count, shape (count + 1, *columns.shape), by doubling
    (``out[h:2h] = Ad^h out[0:h]``): about log2(count) batched products instead of count small ones."""
    out = np.empty((count + 1, *columns.shape))
    out[0] = columns
    ad_h = ad
    have = 1
    while have <= count:
        take = min(have, count + 1 - have)
        out[have:have + take] = ad_h @ out[:take]
        have += take
        if have <= count:
            ad_h = ad_h @ ad_h
    return out


@njit(cache=True)
def _front_model_outputs(
    c4: np.ndarray, d4: np.ndarray, lf_m: float, vx: float, c: np.ndarray, d: np.ndarray
) -> None:
    """C (5x4) and D (5x2) of :func:`build_error_model`, in place: the four outputs of
    ``LinearBicycle.error_outputs`` (``c4``, ``d4``), then the front tyre slip angle
    alpha_f = delta_f - (y_dot + l_f phi_dot) / V_x (linear tyre region)."""
    c[:] = 0.0
    d[:] = 0.0
    c[:4] = c4
    d[:4] = d4
    c[FRONT_SLIP_ANGLE, 1] = -1.0 / vx
    c[FRONT_SLIP_ANGLE, 3] = -lf_m / vx
    d[FRONT_SLIP_ANGLE, 0] = 1.0


def build_error_model(
    bicycle: LinearBicycle,
    vx_mps: float,
    preview_distance_m: float,
    sample_time_s: float,
    rear_ratio: float = 0.0,
) -> DiscreteErrorModel:
    """Rebuild A, B, C, D (section 2) for this V_x and L_eff and discretise them at T; the
    steering input is delta_f with delta_r = ``rear_ratio`` delta_f (0: front steering)."""
    vx = model_speed_mps(vx_mps)
    a, b = bicycle.error_dynamics(vx, rear_ratio)
    ad, bd = discretise_zoh(a, b, sample_time_s)
    c4, d4 = bicycle.error_outputs(vx, preview_distance_m, rear_ratio)
    c = np.empty((5, 4))
    d = np.empty((5, 2))
    _front_model_outputs(c4, d4, bicycle.lf_m, vx, c, d)
    return DiscreteErrorModel(
        vx, preview_distance_m, sample_time_s, ad, bd[:, 0].copy(), bd[:, 1].copy(),
        c, d[:, 0].copy(), d[:, 1].copy(),
    )


def build_free_rear_error_model(
    bicycle: LinearBicycle, vx_mps: float, preview_distance_m: float, sample_time_s: float
) -> DiscreteErrorModel:
    """The error model with delta_f and delta_r as inputs (module docstring), seven outputs."""
    vx = model_speed_mps(vx_mps)
    a, b = bicycle.error_dynamics_both_axles(vx)
    ad, bd = discretise_zoh(a, b, sample_time_s)
    c4, d4 = bicycle.error_outputs(vx, preview_distance_m)
    c = np.zeros((7, 4))
    d = np.zeros((7, 3))
    c[:4] = c4
    d[:4, 0] = d4[:, 0]
    d[:4, 2] = d4[:, 1]
    beta_front = bicycle.slip_compensation_beta(vx)
    d[PREVIEW_DEVIATION, 1] = -preview_distance_m * (1.0 - beta_front)
    c[FRONT_SLIP_ANGLE, 1] = -1.0 / vx
    c[FRONT_SLIP_ANGLE, 3] = -bicycle.lf_m / vx
    d[FRONT_SLIP_ANGLE, 0] = 1.0
    c[BODY_SIDE_SLIP, 1] = 1.0 / vx
    c[REAR_SLIP_ANGLE, 1] = -1.0 / vx
    c[REAR_SLIP_ANGLE, 3] = bicycle.lr_m / vx
    d[REAR_SLIP_ANGLE, 1] = 1.0
    return DiscreteErrorModel(
        vx, preview_distance_m, sample_time_s, ad, bd[:, 0].copy(), bd[:, 2].copy(),
        c, d[:, 0].copy(), d[:, 2].copy(), bd[:, 1].copy(), d[:, 1].copy(),
    )


class Predictor:
    """Roll-out of a :class:`DiscreteErrorModel` over fixed horizons (index tables built once).

    :meth:`predict` returns the free response (dU = 0, wheel angle held at u(k-1), previewed
    demand) and S, the response to the input changes: ``z(k+1..k+Np) = free + S dU``.
    """

    def __init__(self, prediction_horizon: int, control_horizon: int) -> None:
        n_p, n_c = prediction_horizon, control_horizon
        self.prediction_horizon = n_p
        self.control_horizon = n_c
        # S[i-1, :, j] uses the step response i - j steps after move j (zero unless j <= i-1).
        lag = np.arange(1, n_p + 1)[:, None] - np.arange(n_c)[None, :]
        self._input_lag = np.clip(lag, 0, n_p)
        # Index into [0, w_0, .., w_{Np-1}] giving the Toeplitz matrix of the demand convolution.
        conv = np.arange(n_p)[:, None] - np.arange(n_p)[None, :]
        self._toeplitz_index = np.where(conv >= 0, conv + 1, 0)
        # Work buffers: the columns [b_steer, b_demand, x(k)] (and b_rear); a zero rear feedthrough.
        self._columns = np.empty((4, 3))
        self._columns_free_rear = np.empty((4, 4))
        self._no_rear_feedthrough = np.zeros(len(OUTPUT_NAMES))

    @property
    def input_lag(self) -> np.ndarray:
        """``lag[i-1, j]``: the step-response index of S[i-1, :, j] (0: zero, j > i-1)."""
        return self._input_lag

    @property
    def toeplitz_index(self) -> np.ndarray:
        """Index into [0, w_0, .., w_{Np-1}] giving the demand convolution's Toeplitz matrix."""
        return self._toeplitz_index

    def predict(
        self,
        model: DiscreteErrorModel,
        state: np.ndarray,
        previous_steer_rad: float,
        demand_radps: np.ndarray,
        previous_rear_rad: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(free outputs (Np, n_out), S (Np, n_out, Nc)); ``demand_radps[m]`` is phi_dot_des(k+m).
        With a rear input (``model.b_rear``) S has 2 Nc columns: the front moves, then the rear's.
        One compiled call (:func:`_predict_outputs`)."""
        n_p, n_c = self.prediction_horizon, self.control_horizon
        free_rear = model.b_rear is not None
        columns = self._columns_free_rear if free_rear else self._columns
        # Columns: b_steer, b_demand, x(k) (, b_rear), rolled out as Ad^n columns, n = 0..Np.
        columns[:, 0] = model.b_steer
        columns[:, 1] = model.b_demand
        columns[:, 2] = state
        if free_rear:
            columns[:, 3] = model.b_rear
            d_rear = model.d_rear
        else:
            d_rear = self._no_rear_feedthrough[: model.c.shape[0]]
        n_out = model.c.shape[0]
        free = np.empty((n_p, n_out))
        response = np.empty((n_p, n_out, 2 * n_c if free_rear else n_c))
        _predict_outputs(
            model.ad, columns, model.c, model.d_steer, model.d_demand, d_rear, float(previous_steer_rad),
            float(previous_rear_rad), demand_radps, self._toeplitz_index, self._input_lag, free, response,
        )
        return free, response


def doubling_count(count: int) -> int:
    """How many doubling matrices ``Ad^(2^l)`` :func:`power_columns` uses for ``count`` powers."""
    levels, have = 0, 1
    while have <= count:
        have += min(have, count + 1 - have)
        levels += 1
    return levels


@njit(cache=True)
def fill_front_model_inputs(
    a: np.ndarray, b: np.ndarray, sample_time_s: float, doublings: np.ndarray, input_powers: np.ndarray
) -> None:
    """The front model's parts that depend on V_x (and the rear ratio) only, from the continuous
    A, B (``LinearBicycle.error_dynamics``): ZOH at T (:func:`_zoh_exponential`), the doubling
    matrices ``Ad^(2^l)`` of :func:`power_columns` (:func:`_fill_doublings`) and
    ``Ad^n [b_steer, b_demand]``, n = 0..Np (``input_powers``)."""
    n = a.shape[0]
    phi = _zoh_exponential(a, b, sample_time_s)
    _fill_doublings(phi[:n, :n].copy(), doublings)
    for i in range(n):
        input_powers[0, i, 0] = phi[i, n]
        input_powers[0, i, 1] = phi[i, n + 1]
    _apply_doublings(doublings, input_powers)


@njit(cache=True)
def fill_front_input_response(
    input_powers: np.ndarray,
    c4: np.ndarray,
    d4: np.ndarray,
    lf_m: float,
    vx: float,
    input_lag: np.ndarray,
    c: np.ndarray,
    d_demand: np.ndarray,
    input_outputs: np.ndarray,
    step: np.ndarray,
    response: np.ndarray,
) -> None:
    """The parts that depend on V_x and L_eff only: C, D (:func:`_front_model_outputs` from
    ``LinearBicycle.error_outputs``' ``c4``, ``d4``), the input columns' outputs ``C Ad^n
    [b_steer, b_demand]`` through :func:`blas_order_matmul` (each element's chain is that of the
    column alone, so these are the bits of :func:`_predict_outputs`), the steering step response
    (:func:`_step_response`) and S, ``S[i-1, :, j] = step[i - j]`` (Np, 5, Nc)."""
    n_out = c.shape[0]
    d = np.empty((n_out, 2))
    _front_model_outputs(c4, d4, lf_m, vx, c, d)
    for o in range(n_out):
        d_demand[o] = d[o, 1]
    for n in range(input_powers.shape[0]):
        blas_order_matmul(c, input_powers[n], input_outputs[n])
    step[:] = _step_response(input_outputs, 0, d[:, 0].copy())
    n_p, _, n_c = response.shape
    for i in range(n_p):
        for o in range(n_out):
            for j in range(n_c):
                response[i, o, j] = step[input_lag[i, j], o]


@njit(cache=True)
def fill_front_free_response(
    doublings: np.ndarray,
    c: np.ndarray,
    d_demand: np.ndarray,
    input_outputs: np.ndarray,
    step: np.ndarray,
    state: np.ndarray,
    previous_steer_rad: float,
    demand_radps: np.ndarray,
    toeplitz_index: np.ndarray,
    vx: float,
    preview_distance_m: float,
    side_slip_per_yaw_rate_s: float,
    free: np.ndarray,
    reference: np.ndarray,
) -> None:
    """The per-tick rest of the front model's prediction (:func:`fill_front_model_inputs`,
    :func:`fill_front_input_response`) and :func:`reference_outputs`, into ``free`` (Np, 5) and
    ``reference`` (Np, 4): ``Ad^n x(k)`` by the same doubling (:func:`_apply_doublings`), its
    outputs, the demand's convolution with the lower-triangular Toeplitz matrix of w, the free
    response ``C Ad^i x(k) + step[i] u(k-1) + conv + d_demand w(k+i-1)`` in
    :func:`_free_and_step_response`'s order, and :func:`_fill_reference`."""
    n_p, n_out = free.shape
    n_state = state.size
    state_powers = np.empty((n_p + 1, n_state, 1))
    for i in range(n_state):
        state_powers[0, i, 0] = state[i]
    _apply_doublings(doublings, state_powers)
    state_outputs = np.empty((n_p + 1, n_out, 1))
    for n in range(1, n_p + 1):
        blas_order_matmul(c, state_powers[n], state_outputs[n])
    demand_response = _demand_response(demand_radps, toeplitz_index, input_outputs[:n_p, :, 1])
    for i in range(n_p):
        for o in range(n_out):
            value = state_outputs[i + 1, o, 0] + step[i + 1, o] * previous_steer_rad
            value = value + demand_response[i, o]
            free[i, o] = value + demand_radps[i] * d_demand[o]
    _fill_reference(vx, preview_distance_m, demand_radps, side_slip_per_yaw_rate_s, reference)


@intrinsic
def _fused_multiply_add(typingctx, x, y, z):
    """x * y + z rounded once (LLVM's fma), as OpenBLAS's FMA kernels compute it."""
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        double = llvm_ir.DoubleType()
        function = builder.module.declare_intrinsic(
            "llvm.fma", [double], llvm_ir.FunctionType(double, [double, double, double])
        )
        return builder.call(function, args)

    return signature, codegen


@njit(cache=True)
def blas_order_matmul(x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """``out = x @ y`` (2-D) with every element a fused multiply-add chain over k in order from
    0, the order and rounding of OpenBLAS's dgemm kernels with FMA (what numpy's ``@`` calls for
    these matrices), so the result is numpy's bit for bit where numpy's BLAS computes that way."""
    rows, inner = x.shape
    cols = y.shape[1]
    for i in range(rows):
        for j in range(cols):
            total = 0.0
            for k in range(inner):
                total = _fused_multiply_add(x[i, k], y[k, j], total)
            out[i, j] = total


@njit(cache=True)
def blas_order_transposed_matmul(x: np.ndarray, y: np.ndarray, out: np.ndarray) -> None:
    """``out = x.T @ y`` with :func:`blas_order_matmul`'s chains (each element's in order over
    the rows of x and y), the rows taken one after another so that the chains of all elements
    run side by side on contiguous rows (faster for tall x, y; the same bits)."""
    inner, rows = x.shape
    cols = y.shape[1]
    out[:] = 0.0
    for k in range(inner):
        for i in range(rows):
            xki = x[k, i]
            for j in range(cols):
                out[i, j] = _fused_multiply_add(xki, y[k, j], out[i, j])


@njit(cache=True)
def _fill_doublings(ad: np.ndarray, doublings: np.ndarray) -> None:
    """The matrices :func:`power_columns`' doubling multiplies by, ``Ad^(2^l)`` for
    l = 0..levels-1 (each the square of the last through :func:`blas_order_matmul`)."""
    doublings[0] = ad
    for level in range(1, doublings.shape[0]):
        blas_order_matmul(doublings[level - 1], doublings[level - 1], doublings[level])


@njit(cache=True)
def _apply_doublings(doublings: np.ndarray, powers: np.ndarray) -> None:
    """``powers[n] = Ad^n powers[0]``, n = 1..count, by :func:`power_columns`' doubling
    (``powers[h:2h] = Ad^h powers[0:h]``) with the matrices of :func:`_fill_doublings`."""
    count = powers.shape[0] - 1
    have = 1
    level = 0
    while have <= count:
        take = min(have, count + 1 - have)
        for n in range(take):
            blas_order_matmul(doublings[level], powers[n], powers[have + n])
        have += take
        level += 1


@njit(cache=True)
def _fill_power_columns(ad: np.ndarray, columns: np.ndarray, powers: np.ndarray) -> None:
    """:func:`power_columns` into ``powers`` (count + 1, *columns.shape), by the same doubling,
    the products through :func:`blas_order_matmul`."""
    count = powers.shape[0] - 1
    levels = 0
    have = 1
    while have <= count:
        have += min(have, count + 1 - have)
        levels += 1
    doublings = np.empty((max(levels, 1), ad.shape[0], ad.shape[1]))
    _fill_doublings(ad, doublings)
    powers[0] = columns
    _apply_doublings(doublings, powers)


@njit(cache=True)
def _predict_outputs(
    ad: np.ndarray,
    columns: np.ndarray,
    c: np.ndarray,
    d_steer: np.ndarray,
    d_demand: np.ndarray,
    d_rear: np.ndarray,
    previous_steer_rad: float,
    previous_rear_rad: float,
    demand_radps: np.ndarray,
    toeplitz_index: np.ndarray,
    input_lag: np.ndarray,
    free: np.ndarray,
    response: np.ndarray,
) -> None:
    """:meth:`Predictor.predict` in one call, into ``free`` and ``response``.

    The roll-out ``Ad^n columns`` by doubling as :func:`power_columns` does it, ``outputs = C
    Ad^n columns``, the demand's causal convolution as a product with the lower-triangular
    Toeplitz matrix of w (``T[r, l] = w[r - l]``), then :func:`_free_and_step_response`; with a
    fourth column (b_rear) the rear angle's step response ``C sum_{p<n} Ad^p b_r + d_r`` joins
    the free response (times u_r(k-1)) and S's last Nc columns. Products through
    :func:`blas_order_matmul`, element-wise steps in numpy's order.
    """
    n_p, n_out = free.shape
    n_state, width = columns.shape
    powers = np.empty((n_p + 1, n_state, width))
    _fill_power_columns(ad, columns, powers)
    outputs = np.empty((n_p + 1, n_out, width))
    for n in range(n_p + 1):
        blas_order_matmul(c, powers[n], outputs[n])
    demand_response = _demand_response(demand_radps, toeplitz_index, outputs[:n_p, :, 1])
    n_c = input_lag.shape[1]
    _free_and_step_response(
        outputs, d_steer, d_demand, previous_steer_rad, demand_radps, demand_response, input_lag, free,
        response[:, :, :n_c],
    )
    if width == 3:
        return
    rear_step = _step_response(outputs, 3, d_rear)
    for i in range(n_p):
        for o in range(n_out):
            free[i, o] = free[i, o] + rear_step[i + 1, o] * previous_rear_rad
            for j in range(n_c):
                response[i, o, n_c + j] = rear_step[input_lag[i, j], o]


@njit(cache=True)
def _demand_response(
    demand_radps: np.ndarray, toeplitz_index: np.ndarray, demand_outputs: np.ndarray
) -> np.ndarray:
    """The demand's causal convolution ``sum_l w(k+l) C Ad^(i-1-l) b_demand``, (Np, n_out), as the
    product of the lower-triangular Toeplitz matrix of w (``T[r, l] = w[r - l]``) with
    ``demand_outputs`` (``C Ad^n b_demand``, n = 0..Np-1) through :func:`blas_order_matmul`."""
    n_p = toeplitz_index.shape[0]
    toeplitz = np.empty((n_p, n_p))
    for r in range(n_p):
        for col in range(n_p):
            lag = toeplitz_index[r, col]
            toeplitz[r, col] = demand_radps[lag - 1] if lag > 0 else 0.0
    response = np.empty((n_p, demand_outputs.shape[1]))
    blas_order_matmul(toeplitz, demand_outputs, response)
    return response


@njit(cache=True)
def _step_response(outputs: np.ndarray, column: int, feedthrough: np.ndarray) -> np.ndarray:
    """Output step response of the input whose ``C Ad^n b`` is ``outputs[:, :, column]``:
    ``step[n] = C sum_{p<n} Ad^p b + d`` (a running sum, n >= 1), ``step[0] = 0``."""
    n_p = outputs.shape[0] - 1
    n_out = outputs.shape[1]
    step = np.zeros((n_p + 1, n_out))
    for o in range(n_out):
        total = outputs[0, o, column]
        step[1, o] = total + feedthrough[o]
        for n in range(2, n_p + 1):
            total = total + outputs[n - 1, o, column]
            step[n, o] = total + feedthrough[o]
    return step


@njit(cache=True)
def _free_and_step_response(
    outputs: np.ndarray,
    d_steer: np.ndarray,
    d_demand: np.ndarray,
    previous_steer_rad: float,
    demand_radps: np.ndarray,
    demand_response: np.ndarray,
    input_lag: np.ndarray,
    free: np.ndarray,
    response: np.ndarray,
) -> None:
    """The rest of :meth:`Predictor.predict` from ``outputs = C Ad^n [b_s, b_d, x]``, into
    ``free`` (Np, 5) and ``response`` (S, (Np, 5, Nc)).

    Output step response to a unit step of delta_f: ``step[n] = C sum_{p<n} Ad^p b_s + d_s``
    (n >= 1, a running sum), ``step[0] = 0``; ``S[i-1, :, j] = step[i - j]`` (zero for j > i-1,
    the lag table's 0). Free response ``C Ad^i x(k) + step[i] u(k-1)``, plus the demand's
    convolution ``demand_response`` and its feedthrough ``d_demand w(k+i-1)``.
    """
    n_p, n_out = free.shape
    step = _step_response(outputs, 0, d_steer)
    for i in range(n_p):
        for o in range(n_out):
            value = outputs[i + 1, o, 2] + step[i + 1, o] * previous_steer_rad
            value = value + demand_response[i, o]
            free[i, o] = value + demand_radps[i] * d_demand[o]
            for j in range(response.shape[2]):
                response[i, o, j] = step[input_lag[i, j], o]


def reference_outputs(
    bicycle: LinearBicycle,
    vx_mps: float,
    preview_distance_m: float,
    demand_radps: np.ndarray,
    side_slip_per_yaw_rate_s: float | None = None,
) -> np.ndarray:
    """Output references r(k+1..k+Np) for [dy, dphi, y_L2slipcomp, phi_dot], shape (Np, 4).

    The outputs the model produces on exact steady tracking of a path whose yaw-rate demand is
    phi_dot_des: dy = 0; dphi = k_slip phi_dot_des, the body side-slip angle the car needs to
    corner (``k_slip = G_{delta_f,y_dot} / (V_x G_{delta_f,phi_dot})``); phi_dot = phi_dot_des;
    y_L2slipcomp = L_eff^2 phi_dot_des / (2 V_x), the path's own bend over L_eff. With these every
    output error vanishes on exact tracking. ``demand_radps[i-1]`` pairs with z(k+i).
    ``side_slip_per_yaw_rate_s`` is that k_slip of the steering mode's steady state (default:
    front steering's; :meth:`LinearBicycle.side_slip_per_yaw_rate_s`).
    """
    vx = model_speed_mps(vx_mps)
    if side_slip_per_yaw_rate_s is None:
        side_slip_per_yaw_rate_s = bicycle.side_slip_per_yaw_rate_s(vx)
    ref = np.empty((demand_radps.size, NUM_WEIGHTED_OUTPUTS))
    _fill_reference(
        float(vx), float(preview_distance_m), demand_radps, float(side_slip_per_yaw_rate_s), ref
    )
    return ref


@njit(cache=True)
def _fill_reference(
    vx: float, preview_distance_m: float, demand_radps: np.ndarray, side_slip_per_yaw_rate_s: float,
    reference: np.ndarray,
) -> None:
    """:func:`reference_outputs` into ``reference`` (Np, 4), ``vx`` the model speed."""
    preview_squared = preview_distance_m**2
    for i in range(demand_radps.size):
        demand = demand_radps[i]
        reference[i, LATERAL_DEVIATION] = 0.0
        reference[i, HEADING_ERROR] = side_slip_per_yaw_rate_s * demand
        reference[i, PREVIEW_DEVIATION] = preview_squared * demand / (2.0 * vx)
        reference[i, YAW_RATE] = demand


def preview_yaw_rate_demand(
    path: ReferencePath, arc_length_m: float, vx_mps: float, sample_time_s: float, steps: int
) -> np.ndarray:
    """phi_dot_des(k+m) = kappa(s_m) v_m, m = 0..steps-1, along the predicted arc length.

    ``s_0`` is the vehicle's projection, ``s_{m+1} = s_m + v_m T``; v_m is the current speed plus
    the planned-speed change from s_0 to s_m (the profile's shape anchored at the actual speed,
    since the actual speed maps arc length to time). Beyond the path's end the path runs straight
    on (kappa = 0).
    """
    demand = np.empty(steps)
    _fill_yaw_rate_demand(
        path.s, path.speed, path.curvature, float(arc_length_m), float(vx_mps), float(sample_time_s), demand
    )
    return demand


@njit(cache=True)
def _fill_yaw_rate_demand(
    path_s: np.ndarray,
    path_speed: np.ndarray,
    path_curvature: np.ndarray,
    arc_length_m: float,
    vx_mps: float,
    sample_time_s: float,
    demand: np.ndarray,
) -> None:
    """:func:`preview_yaw_rate_demand` into ``demand`` (numpy's interpolation, numba's copy of it;
    the running sum in order)."""
    steps = demand.size
    speed_now = max(vx_mps, 0.0)
    profile_here = np.interp(arc_length_m, path_s, path_speed)
    s_guess = np.empty(steps)
    for m in range(steps):
        s_guess[m] = arc_length_m + speed_now * (m * sample_time_s)
    speeds = np.interp(s_guess, path_s, path_speed)
    for m in range(steps):
        speeds[m] = max(speed_now + speeds[m] - profile_here, 0.0)
    arc = np.empty(steps)
    arc[0] = arc_length_m
    total = 0.0
    for m in range(1, steps):
        total = total + speeds[m - 1] * sample_time_s
        arc[m] = total
    for m in range(1, steps):
        arc[m] = arc[m] + arc_length_m
    curvature = np.interp(arc, path_s, path_curvature)
    length_m = path_s[-1]
    for m in range(steps):
        if arc[m] > length_m:
            curvature[m] = 0.0
        demand[m] = curvature[m] * speeds[m]


def predict_state_over_delay(
    bicycle: LinearBicycle,
    state: np.ndarray,
    vx_mps: float,
    path: ReferencePath,
    arc_length_m: float,
    duration_s: float,
    steer_change_times_s: np.ndarray,
    steer_angles_rad: np.ndarray,
    max_substep_s: float = 0.01,
    rear_ratio: float = 0.0,
    rear_angles_rad: np.ndarray | None = None,
) -> tuple[np.ndarray, float]:
    """The error state ``duration_s`` after the measured one, and the arc length then.

    Delay compensation (not in the paper): the section-2 error model is integrated exactly (ZOH,
    equal substeps of at most ``max_substep_s``) at constant V_x with the wheel angle that acts
    at each substep's midpoint, ``steer_angles_rad[j]`` from ``steer_change_times_s[j]`` on
    (times relative to the measured state's instant, ascending; the first angle also before its
    time), and the yaw-rate demand ``kappa(s) V_x`` of the path at the midpoint's arc length
    (straight beyond the path's end). The arc length advances by ``V_x duration_s``. The rear
    axle follows ``rear_ratio`` times the front angle (four_wheel mode's schedule), or with
    ``rear_angles_rad`` (free rear steering) those angles, at the same change times.
    """
    if duration_s <= 0.0:
        return np.asarray(state, dtype=float), float(arc_length_m)
    vx = model_speed_mps(vx_mps)
    steps = max(1, math.ceil(duration_s / max_substep_s - 1.0e-9))
    substep = duration_s / steps
    if rear_angles_rad is None:
        a, b = bicycle.error_dynamics(vx, rear_ratio)
        rear = np.empty(0)
    else:
        a, b = bicycle.error_dynamics_both_axles(vx)
        rear = np.ascontiguousarray(rear_angles_rad, dtype=float)
    # x(N) = Ad^N x(0) + sum_n Ad^n Bd u_(N-1-n): the powers applied to [Bd, x(0)], then one
    # contraction with the inputs in reverse order (numpy's, as before: its summation order).
    width = b.shape[1]
    powers = np.empty((steps + 1, 4, width + 1))
    inputs = np.empty((steps, width))
    _delay_powers_and_inputs(
        # Contiguous: a strided column would compile the kernel again for another array layout.
        a, b, substep, np.ascontiguousarray(state, dtype=float),
        np.ascontiguousarray(steer_change_times_s, dtype=float),
        np.ascontiguousarray(steer_angles_rad, dtype=float), rear, path.s, path.curvature,
        float(arc_length_m), max(float(vx_mps), 0.0), powers, inputs,
    )
    x = powers[steps, :, width] + np.einsum("nij,nj->i", powers[:steps, :, :width], inputs)
    return x, float(arc_length_m + max(vx_mps, 0.0) * duration_s)


@njit(cache=True)
def _delay_powers_and_inputs(
    a: np.ndarray,
    b: np.ndarray,
    substep_s: float,
    state: np.ndarray,
    change_times_s: np.ndarray,
    steer_angles_rad: np.ndarray,
    rear_angles_rad: np.ndarray,
    path_s: np.ndarray,
    path_curvature: np.ndarray,
    arc_length_m: float,
    speed_mps: float,
    powers: np.ndarray,
    inputs: np.ndarray,
) -> None:
    """:func:`predict_state_over_delay` up to the contraction, into ``powers`` (Ad^n [Bd, x(0)],
    n = 0..steps) and ``inputs`` (the substeps' inputs, last first): ZOH at the substep, the
    angle acting at each substep's midpoint (the last change at or before it; the first angle
    before the first change), the yaw-rate demand kappa(s) V_x at the midpoint's arc length
    (numpy's interpolation, numba's copy of it; straight beyond the path's end)."""
    n = a.shape[0]
    steps, width = inputs.shape
    phi = _zoh_exponential(a, b, substep_s)
    columns = np.empty((n, width + 1))
    for i in range(n):
        for j in range(width):
            columns[i, j] = phi[i, n + j]
        columns[i, width] = state[i]
    _fill_power_columns(phi[:n, :n].copy(), columns, powers)
    arc = np.empty(steps)
    for m in range(steps):
        arc[m] = arc_length_m + speed_mps * ((m + 0.5) * substep_s)
    curvature = np.interp(arc, path_s, path_curvature)
    length_m = path_s[-1]
    for m in range(steps):
        mid_time = (m + 0.5) * substep_s
        acting = 0
        while acting + 1 < change_times_s.size and change_times_s[acting + 1] <= mid_time:
            acting += 1
        if arc[m] > length_m:
            curvature[m] = 0.0
        row = steps - 1 - m
        inputs[row, 0] = steer_angles_rad[acting]
        if rear_angles_rad.size:
            inputs[row, 1] = rear_angles_rad[acting]
        inputs[row, width - 1] = curvature[m] * speed_mps
