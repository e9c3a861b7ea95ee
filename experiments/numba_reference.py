"""The closed-loop two-stage valve (seed 000, 12 states) as numba-compiled code: the baseline a
performance-minded user would write, for the benchmarks.

It is a line-by-line port of :class:`experiments.numpy_reference.TwoStageReference` (closed
loop, proportional controller, step reference) to scalar code that numba compiles: the same
equations, parameters read from one flat float64 vector instead of a dict. Beside the
right-hand side it offers

* :func:`tsit5_solve`: an adaptive explicit Runge-Kutta with jaxsv's default method, Tsitouras'
  5(4) pair, its 5th-order dense output, and the same PI step-size rule as diffrax's
  ``PIDController(pcoeff=0.4, icoeff=0.3)`` (RMS norm of ``err / (atol + rtol max(|y0|, |y1|))``,
  safety 0.9, factors within [0.2, 10], error order 5), restarted at the step input's jump as
  jaxsv clips its steps there;
* :func:`scaled_rhs` / :func:`scaled_jacobian`: the scaled field ``dz/dt = f(t, z s) / s`` and its
  forward-difference Jacobian, for ``scipy.integrate.odeint`` and ``solve_ivp``.

numba is a benchmark-only dependency (``pip install -e ".[bench]"``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from experiments.numpy_reference import Fluid, TwoStageReference

# the parameters the right-hand side reads, in the order of the flat vector
KEYS = (
    "supply.temperature", "supply.pressure", "supply.return_pressure",
    "fluid.rho15", "fluid.alpha_T", "fluid.K_T40", "fluid.b_T", "fluid.K_prime", "fluid.gamma",
    "fluid.air_fraction", "fluid.polytropic_n",
    "controller.K_i", "controller.K_p", "lvdt.K_lvdt", "lvdt.tau",
    "torque_motor.arm_a", "torque_motor.gap_g", "torque_motor.gap_area", "torque_motor.M0", "torque_motor.Nc",
    "torque_motor.Rc", "torque_motor.Lc",
    "pilot.r_flapper", "pilot.xf0", "pilot.Cdf", "pilot.Cd0", "pilot.contact_width", "pilot.DN1", "pilot.DN2",
    "pilot.D01", "pilot.D02", "pilot.Re_cr", "pilot.k_contact", "pilot.c_contact",
    "feedback_spring.arm", "feedback_spring.offset", "feedback_spring.Kf",
    "armature.Ka", "armature.Ba", "armature.Ja",
    "spool.d_spool", "spool.Vv0", "spool.Cv", "spool.jet_angle", "spool.damping_length", "spool.Bv", "spool.Ks",
    "spool.F_coulomb", "spool.v_friction", "spool.xv_max", "spool.k_stop", "spool.c_stop", "spool.stop_width",
    "spool.Mv",
    "ports.w", "ports.Cd", "ports.c_r", "ports.edge_radius", "ports.Re_cr",
    "ports.lap_PA", "ports.lap_AT", "ports.lap_PB", "ports.lap_BT",
    "actuator.Ap", "actuator.Cip", "actuator.Cep", "actuator.stroke", "actuator.k_stop", "actuator.c_stop",
    "actuator.stop_width", "actuator.Bp", "actuator.Mp", "actuator.Vp0",
    "fluid.walther_A", "fluid.walther_B", "fluid.alpha_p",  # viscosity: enters through NU only
)
_I = {k: i for i, k in enumerate(KEYS)}
# two derived constants the NumPy model computes once per parameter set: oil density and
# kinematic viscosity at the mean circuit pressure
RHO, NU = len(KEYS), len(KEYS) + 1
N_STATES = 12  # current, theta, omega, x_v, v_v, P1, P2, x_p, v_p, P_A, P_B, e_p

MU0 = 4e-7 * math.pi
P_ATM = 101325.0
T40, T15 = 273.15 + 40.0, 273.15 + 15.0


def parameter_vector(values: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(flat parameter vector, state scales, rest state) of a :func:`flat_values` dict."""
    ref = TwoStageReference(values, loop="closed")
    p = np.array([values[k] for k in KEYS] + [ref.rho, ref.nu], dtype=np.float64)
    return p, ref.scales(), ref.initial_state()


def with_oil(p: np.ndarray) -> np.ndarray:
    """``p`` with its oil density and viscosity (RHO, NU) recomputed from its own entries
    (temperature, pressures, fluid), as the NumPy model does once per parameter set."""
    v = dict(zip(KEYS, (float(x) for x in p[: len(KEYS)])))
    fluid, T, pm = Fluid(v), v["supply.temperature"], 0.5 * (v["supply.pressure"] + v["supply.return_pressure"])
    out = p.copy()
    out[RHO], out[NU] = fluid.rho(T, pm), fluid.nu(T, pm)
    return out


def open_current_vector(values: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """As :func:`parameter_vector`, for the current-driven valve on open ports (6 states:
    theta, omega, x_v, v_v, P1, P2)."""
    p, scale, x0 = parameter_vector(values)
    return p, scale[1:7], x0[1:7]


@numba.njit(cache=True, inline="always")
def _ramp(x, w):
    # softplus ramp w log(1 + e^(x/w)), overflow-safe (numpy's logaddexp)
    z = x / w
    return w * (max(z, 0.0) + math.log1p(math.exp(-abs(z))))


@numba.njit(cache=True, inline="always")
def _orifice(cd, area, dh, dp, rho, nu, re_cr):
    c = 0.5 * rho * (re_cr * nu / cd) ** 2
    return cd * area * math.sqrt(2.0 / rho) * dp * dh / (dp * dp * dh**4 + c * c) ** 0.25


@numba.njit(cache=True, inline="always")
def _stop(x, v, xmax, k, c, w):
    whi = 1.0 / (1.0 + math.exp(-(x - xmax) / w)) if (x - xmax) / w > -700 else 0.0
    wlo = 1.0 / (1.0 + math.exp((x + xmax) / w)) if -(x + xmax) / w > -700 else 0.0
    return -k * (_ramp(x - xmax, w) - _ramp(-x - xmax, w)) - c * v * (whi + wlo)


@numba.njit(cache=True, inline="always")
def _beta(p, P, T):
    E = P[8] * (P[5] * math.exp(-P[6] * (T - T40)) + P[7] * p)
    n, air = P[10], P[9]
    pa = _ramp(p + P_ATM - 5e3, 1e3) + 5e3
    num = 1.0 + air * (P_ATM / pa) ** (1.0 / n)
    den = 1.0 + air * P_ATM ** (1.0 / n) * E / (n * pa ** ((n + 1.0) / n))
    return E * num / den


@numba.njit(cache=True, inline="always")
def _sab(z):
    return math.sqrt(z * z + 1e6) - 1e3


@numba.njit(cache=True, inline="always")
def _valve(di, th, om, xv, vv, P1, P2, PA, PB, P, d):
    """The valve (seed 000 eqs. 2-7, 13): d[1..6] = d(theta, omega, x_v, v_v, P1, P2)/dt;
    returns the port flows (Q_A, Q_B) and the coil's back-EMF constant K_t."""
    T, Ps, Pr, rho, nu = P[0], P[1], P[2], P[RHO], P[NU]
    mu = rho * nu
    # torque motor (Merritt's four-gap motor)
    a, g, Ag, M0, Nc = P[15], P[16], P[17], P[18], P[19]
    Rg = g / (MU0 * Ag)
    Kt = 2 * (a / g) * Nc * M0 / (2 * Rg)
    phi1 = (M0 + Nc * di) / (2 * Rg * (1 - a * th / g))
    phi2 = (M0 - Nc * di) / (2 * Rg * (1 + a * th / g))
    Td = a / (MU0 * Ag) * (phi1**2 - phi2**2)
    # pilot
    r, xf0, Cdf, Cd0, wc, DN1, DN2, D01, D02, Re_p = P[22], P[23], P[24], P[25], P[26], P[27], P[28], P[29], P[30], P[31]
    x1, x2 = _ramp(xf0 - r * th, wc), _ramp(xf0 + r * th, wc)
    Qin1 = _orifice(Cd0, math.pi * D01**2 / 4, D01, Ps - P1, rho, nu, Re_p)
    Qin2 = _orifice(Cd0, math.pi * D02**2 / 4, D02, Ps - P2, rho, nu, Re_p)
    Qn1 = _orifice(Cdf, math.pi * DN1 * x1, 2 * x1, P1 - Pr, rho, nu, Re_p)
    Qn2 = _orifice(Cdf, math.pi * DN2 * x2, 2 * x2, P2 - Pr, rho, nu, Re_p)
    F1 = (P1 - Pr) * math.pi * DN1**2 / 4 * (1 + 16 * Cdf**2 * x1**2 / DN1**2)
    F2 = (P2 - Pr) * math.pi * DN2**2 / 4 * (1 + 16 * Cdf**2 * x2**2 / DN2**2)
    T_contact = r * _stop(r * th, r * om, xf0, P[32], P[33], wc)
    # feedback spring and armature (eqs. 2-3, 5)
    delta = xv + P[34] * th + P[35]
    Kf = P[36]
    Tq = Td + r * (F2 - F1) + T_contact - P[34] * Kf * delta
    d[1] = om
    d[2] = (Tq - P[37] * th - P[38] * om) / P[39]
    # spool end chambers (eqs. 6-7)
    Av = math.pi * P[40] ** 2 / 4
    V1, V2 = P[41] + Av * xv, P[41] - Av * xv
    d[5] = _beta(P1, P, T) / V1 * (Qin1 - Qn1 - Av * vv)
    d[6] = _beta(P2, P, T) / V2 * (Qin2 - Qn2 + Av * vv)
    # metering edges (eq. 13, laps; slit from the sleeve corner to the rounded spool corner across
    # the radial clearance, covered land in series, laminar-turbulent blend)
    w, Cd, cr, R, Re_s = P[54], P[55], P[56], P[57], P[58]
    kink = (cr + R) / 64
    k = 2 * Cd * P[42] * math.cos(P[43])
    QA = QB = F_ss = 0.0
    for j in range(4):
        if j == 0:
            hj, dp, sg = xv - P[59], Ps - PA, 1.0
        elif j == 1:
            hj, dp, sg = -xv - P[60], PA - Pr, -1.0
        elif j == 2:
            hj, dp, sg = -xv - P[61], Ps - PB, -1.0
        else:
            hj, dp, sg = xv - P[62], PB - Pr, 1.0
        sj = _ramp(hj + R, kink)
        gap = math.sqrt(sj * sj + (cr + R) ** 2) - R
        r_lam, r_turb = Re_s * mu / (4 * Cd * Cd * w * gap * gap), rho / (2 * (Cd * w * gap) ** 2)
        r_land = 12 * mu * _ramp(-hj - R, kink) / (w * cr**3)
        q = dp / (r_land + (r_lam**4 + (r_turb * dp) ** 2) ** 0.25)
        if j == 0:
            QA += q
        elif j == 1:
            QA -= q
        elif j == 2:
            QB -= q
        else:
            QB += q
        F_ss -= k * sg * w * gap * _sab(dp)
    # flow forces and spool (eqs. 4-5)
    drop = _ramp(Ps - Pr - _sab(PA - PB), 1e3) + 1.0
    F_tr = -P[44] * Cd * w * math.sqrt(rho * drop) * vv
    F = ((P1 - P2) * Av - P[45] * vv - Kf * delta - P[46] * xv + F_ss + F_tr
         - P[47] * math.tanh(vv / P[48]) + _stop(xv, vv, P[49], P[50], P[51], P[52]))
    d[3], d[4] = vv, F / P[53]
    return QA, QB, Kt


@numba.njit(cache=True, nogil=True)
def rhs(t, x, P, amp, t_step, d):
    """dx/dt of the closed loop (12 states) into ``d``; reference ``amp`` [V] from ``t_step`` [s]."""
    T = P[0]
    di, xp, vp, PA, PB, ep = x[0], x[7], x[8], x[9], x[10], x[11]
    # electronics: controller (eq. 14) and LVDT (eq. 12)
    e_g = P[11] * (amp if t >= t_step else 0.0) - P[12] * ep
    d[11] = (P[13] * xp - ep) / P[14]
    QA, QB, Kt = _valve(di, x[1], x[2], x[3], x[4], x[5], x[6], PA, PB, P, d)
    d[0] = (e_g - 0.5 * P[20] * di - Kt * x[2]) / P[21]  # coil (eq. 1)
    # actuator (eqs. 8-11)
    Ap, Cip, Cep = P[63], P[64], P[65]
    Fst = _stop(xp, vp, P[66], P[67], P[68], P[69])
    d[7] = vp
    d[8] = (Ap * (PA - PB) - P[70] * vp + Fst) / P[71]
    d[9] = _beta(PA, P, T) / (P[72] + Ap * xp) * (QA - Ap * vp - Cip * (PA - PB) - Cep * PA)
    d[10] = _beta(PB, P, T) / (P[72] - Ap * xp) * (Ap * vp - QB + Cip * (PA - PB) - Cep * PB)


@numba.njit(cache=True, nogil=True)
def rhs_open_current(t, x, P, amp, t_step, d):
    """Open loop, current drive, open ports (no load): 6 states (theta, omega, x_v, v_v, P1, P2)
    into ``d[0:6]``; current step ``amp`` [A] from ``t_step`` [s]; returns the load flow Q_L [m^3/s]."""
    mid = 0.5 * (P[1] + P[2])
    dd = np.empty(7)
    QA, QB, _ = _valve(amp if t >= t_step else 0.0, x[0], x[1], x[2], x[3], x[4], x[5], mid, mid, P, dd)
    for i in range(6):
        d[i] = dd[i + 1]
    return 0.5 * (QA + QB)


@numba.njit(cache=True, inline="always")
def _field(z, t, P, scale, amp, tq, xbuf, out):
    # scaled field into out, no allocation (the integrator's inner loop); the state's size
    # says which model: 12 the closed loop, 6 the current-driven valve on open ports
    n = z.size
    for i in range(n):
        xbuf[i] = z[i] * scale[i]
    if n == N_STATES:
        rhs(t, xbuf, P, amp, tq, out)
    else:
        rhs_open_current(t, xbuf, P, amp, tq, out)
    for i in range(n):
        out[i] /= scale[i]


@numba.njit(cache=True, nogil=True)
def scaled_rhs(z, t, P, scale, amp, t_step):
    """dz/dt for z = x / scale (12 states: closed loop; 6: open loop, current drive), in
    ``odeint``'s argument order ``(y, t, *args)``."""
    out = np.empty(z.size)
    _field(z, t, P, scale, amp, t_step, np.empty(z.size), out)
    return out


@numba.njit(cache=True, nogil=True)
def load_flow(Z, ts, P, scale, amp, t_step):
    """The open-loop valve's load flow Q_L [m^3/s] along scaled trajectories ``Z`` (times, 6)."""
    out = np.empty(ts.size)
    d = np.empty(6)
    for i in range(ts.size):
        out[i] = rhs_open_current(ts[i], Z[i] * scale, P, amp, t_step, d)
    return out


@numba.njit(cache=True, nogil=True)
def scaled_jacobian(z, t, P, scale, amp, t_step):
    """Forward-difference Jacobian of :func:`scaled_rhs` (what scipy would otherwise compute in Python)."""
    f0 = scaled_rhs(z, t, P, scale, amp, t_step)
    n = z.size
    J = np.empty((n, n))
    zz = z.copy()
    for j in range(n):
        h = 1.5e-8 * max(1.0, abs(z[j]))
        zz[j] = z[j] + h
        J[:, j] = (scaled_rhs(zz, t, P, scale, amp, t_step) - f0) / h
        zz[j] = z[j]
    return J


# Tsitouras 5(4) tableau (Tsitouras 2011, as in diffrax._solver.tsit5)
_A = np.zeros((7, 6))
_A[1, :1] = [0.161]
_A[2, :2] = [-0.008480655492356989, 0.335480655492357]
_A[3, :3] = [2.8971530571054935, -6.359448489975075, 4.3622954328695815]
_A[4, :4] = [5.325864828439257, -11.748883564062828, 7.4955393428898365, -0.09249506636175525]
_A[5, :5] = [5.86145544294642, -12.92096931784711, 8.159367898576159, -0.071584973281401, -0.028269050394068383]
_A[6, :6] = [0.09646076681806523, 0.01, 0.4798896504144996, 1.379008574103742, -3.290069515436081, 2.324710524099774]
_B = _A[6].copy()
_E = np.array([
    0.09646076681806523 - 0.09468075576583945, 0.01 - 0.009183565540343254, 0.4798896504144996 - 0.48777052842476155,
    1.379008574103742 - 1.234297566930479, -3.290069515436081 + 2.7077123499835256, 2.324710524099774 - 1.8666284181705870,
    -1.0 / 66.0,
])
_C = np.array([0.0, 0.161, 0.327, 0.9, 0.9800255409045097, 1.0, 1.0])


@numba.njit(cache=True, inline="always")
def _dense_weights(s, b):
    # Tsit5's 5th-order continuous extension at s in [0, 1]
    b[0] = -1.0530884977290216 * s * (s - 1.3299890189751412) * (s * s - 1.4364028541716351 * s + 0.7139816917074209)
    b[1] = 0.1017 * s * s * (s * s - 2.1966568338249754 * s + 1.2949852507374631)
    b[2] = 2.490627285651252793 * s * s * (s * s - 2.38535645472061657 * s + 1.57803468208092486)
    b[3] = -16.54810288924490272 * (s - 1.21712927295533244) * (s - 0.61620406037800089) * s * s
    b[4] = 47.37952196281928122 * (s - 1.203071208372362603) * (s - 0.658047292653547382) * s * s
    b[5] = -34.87065786149660974 * (s - 1.2) * (s - 0.666666666666666667) * s * s
    b[6] = 2.5 * (s - 1.0) * (s - 0.6) * s * s


@numba.njit(cache=True, nogil=True)
def _initial_step(t0, y0, f0, P, scale, amp, t_step, rtol, atol):
    # Hairer-Norsett-Wanner's starting step, as diffrax's PIDController.init
    n = y0.size
    sc = atol + np.abs(y0) * rtol
    d0 = math.sqrt(np.sum((y0 / sc) ** 2) / n)
    d1 = math.sqrt(np.sum((f0 / sc) ** 2) / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    f1 = scaled_rhs(y0 + h0 * f0, t0 + h0, P, scale, amp, t_step)
    d2 = math.sqrt(np.sum(((f1 - f0) / sc) ** 2) / n) / h0
    md = max(d1, d2)
    h1 = max(1e-6, h0 * 1e-3) if md <= 1e-15 else (0.01 / md) ** (1.0 / 5.0)
    return min(100.0 * h0, h1)


@numba.njit(cache=True, nogil=True)
def tsit5_solve(z0, ts, P, scale, amp, t_step, rtol, atol, max_steps):
    """Scaled states at the output times ``ts`` (from ``ts[0]``), and (accepted, rejected) steps.

    Raises if ``max_steps`` (accepted plus rejected) is exceeded or the step size underflows."""
    n = z0.size
    out = np.empty((ts.size, n))
    k = np.empty((7, n))
    b = np.empty(7)
    ys = np.empty(n)
    y1 = np.empty(n)
    xbuf = np.empty(n)
    y = z0.copy()
    t = ts[0]
    t_end = ts[-1]
    out[0] = y
    i_out = 1
    accepted = rejected = 0
    # the reference jumps at t_step: integrate up to it with the old value, then restart from it
    # with the new one (jaxsv clips its steps to the jump likewise)
    jump = ts[0] < t_step < t_end
    for seg in range(2 if jump else 1):
        t_seg = t_step if (jump and seg == 0) else t_end
        tq = np.inf if (jump and seg == 0) else (-np.inf if jump else t_step)  # reference seen in this segment
        _field(y, t, P, scale, amp, tq, xbuf, k[0])
        h = _initial_step(t, y, k[0], P, scale, amp, tq, rtol, atol)
        prev_inv = 1.0
        while t < t_seg:
            if accepted + rejected >= max_steps:
                raise RuntimeError("tsit5_solve: max_steps reached")
            last = h >= t_seg - t
            if last:
                h = t_seg - t
            if h < 1e-14 * max(1.0, abs(t)):
                raise RuntimeError("tsit5_solve: step size underflow")
            for s in range(1, 7):
                for i in range(n):
                    acc = y[i]
                    for j in range(s):
                        acc += h * _A[s, j] * k[j, i]
                    ys[i] = acc
                _field(ys, t + _C[s] * h, P, scale, amp, tq, xbuf, k[s])
            e2 = 0.0
            for i in range(n):
                y1[i] = ys[i]  # stage 7 sits at the solution (FSAL)
                err = 0.0
                for j in range(7):
                    err += _E[j] * k[j, i]
                sc = atol + max(abs(y[i]), abs(y1[i])) * rtol
                e2 += (h * err / sc) ** 2
            e = math.sqrt(e2 / n)
            keep = e < 1.0
            inv = 1.0 / e if e > 0.0 else 1e10
            fac = 0.9 * inv ** (0.7 / 5.0) * prev_inv ** (-0.4 / 5.0)
            fac = min(max(fac, 1.0 if keep else 0.2), 10.0 if keep else 0.9)
            if keep:
                t1 = t_seg if last else t + h
                while i_out < ts.size and ts[i_out] <= t1:
                    _dense_weights((ts[i_out] - t) / h, b)
                    for i in range(n):
                        acc = y[i]
                        for j in range(7):
                            acc += h * b[j] * k[j, i]
                        out[i_out, i] = acc
                    i_out += 1
                for i in range(n):
                    y[i] = y1[i]
                    k[0, i] = k[6, i]  # first same as last
                t = t1
                prev_inv = inv
                accepted += 1
            else:
                rejected += 1
            h = h * fac
    while i_out < ts.size:
        out[i_out] = y
        i_out += 1
    return out, accepted, rejected


@numba.njit(parallel=True, cache=True)
def tsit5_batch(Z0, ts, Ps, scales, amp, t_step, rtol, atol, max_steps):
    """:func:`tsit5_solve` for every row of ``Z0``/``Ps``/``scales``, over all cores (numba prange);
    returns the scaled trajectories ``(batch, times, states)`` and each solve's step count."""
    nb = Z0.shape[0]
    out = np.empty((nb, ts.size, Z0.shape[1]))
    steps = np.empty(nb, np.int64)
    for i in numba.prange(nb):
        o, acc, rej = tsit5_solve(Z0[i], ts, Ps[i], scales[i], amp, t_step, rtol, atol, max_steps)
        out[i] = o
        steps[i] = acc + rej
    return out, steps


@numba.njit(cache=True, nogil=True)
def central_jacobian(z, P, scale, current):
    """Central-difference Jacobian of the open-loop field (6 scaled states) at a constant
    ``current`` [A], in 1/s, and the input column d(dz/dt)/d(current) [1/(s A)]."""
    n = z.size
    J = np.empty((n, n))
    zz = z.copy()
    for j in range(n):
        h = 1e-7 * max(1.0, abs(z[j]))
        zz[j] = z[j] + h
        fp = scaled_rhs(zz, 0.0, P, scale, current, -np.inf)
        zz[j] = z[j] - h
        fm = scaled_rhs(zz, 0.0, P, scale, current, -np.inf)
        zz[j] = z[j]
        J[:, j] = (fp - fm) / (2 * h)
    hi = 1e-7 * max(1e-3, abs(current))
    B = (scaled_rhs(z, 0.0, P, scale, current + hi, -np.inf) - scaled_rhs(z, 0.0, P, scale, current - hi, -np.inf)) / (2 * hi)
    return J, B


@numba.njit(cache=True, nogil=True)
def operating_point(z0, P, scale, current):
    """Newton's method on the open-loop field at a constant ``current`` from ``z0`` (scaled),
    with central-difference Jacobians; stops at |dz| < 1e-12 + 1e-10 |z| (jaxsv's test)."""
    z = z0.copy()
    for _ in range(50):
        J, _ = central_jacobian(z, P, scale, current)
        dz = np.linalg.solve(J, scaled_rhs(z, 0.0, P, scale, current, -np.inf))
        z = z - dz
        if np.max(np.abs(dz)) < 1e-12 + 1e-10 * np.max(np.abs(z)):
            return z, True
    return z, False
