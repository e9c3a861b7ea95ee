"""The double-redundancy valve (DREHSV, seed 002) on its no-load bench as numba-compiled code: the
baseline a performance-minded user would write, for ``experiments/benchmark_simulate.py
--drehsv-only``.

An independent port of the bench unit's 34 states (per pilot channel k = 0..3: coil current
``i``, armature ``theta``, ``omega``, centre ``x_g``, ``v_g``, piston chambers ``P1``, ``P2``;
the spool ``x_v``, ``v_v``; per channel the LVDT ``y``), written from the equations in the
docstrings of ``jaxsv/components/magnetic_motor.py`` (eqs. 1-5 and the coil),
``spring_tube.py`` (eqs. 6-8), ``flapper_nozzle.py`` (the bridge and the jet force),
``double_spool.py`` (eqs. 10, 18), ``spool_ports.py`` / ``spool.py`` (eq. 17, the flow force) and
``spool_loop.py`` (LVDT and controller), with every smooth regularisation of ``jaxsv/physics.py``
and ``jaxsv/fluids.py``: the same equations, the parameters read from one flat float64 vector.
On the no-load bench both systems' ports sit at half their supply (``P_A = P_B = (Ps + Pr) / 2``,
no states), so the port flows feed nothing back and are not computed; the steady flow force
needs only the edges' areas and pressure drops. Channels 0 and 2 are fed by hydraulic system 1,
1 and 3 by system 2 (seed 002 Fig. 1, :data:`CHANNEL_SYSTEM`).

Beside the right-hand side: :func:`scaled_rhs` / :func:`scaled_jacobian` (``dz/dt = f(z s) / s``
and its forward-difference Jacobian, for ``scipy.integrate``; ``experiments/numba_fields.py``'s
numerics on this ``rhs``), :func:`state_scales` and :func:`rest_state`.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from experiments import numba_fields as nf
from experiments.numba_reference import _beta, _orifice, _ramp, _sab, _stop
from experiments.numpy_reference import Fluid

N_CHANNELS, N_SYSTEMS = 4, 2
CHANNEL_SYSTEM = (0, 1, 0, 1)  # hydraulic system (0: system 1) of each pilot channel
N_STATES = 7 * N_CHANNELS + 2 + N_CHANNELS
# state offsets: per channel i, theta, omega, x_g, v_g, P1, P2 (4 each), then x_v, v_v, then y (4)
S_I, S_TH, S_OM, S_XG, S_VG, S_P1, S_P2 = (k * N_CHANNELS for k in range(7))
S_XV, S_VV, S_Y = 7 * N_CHANNELS, 7 * N_CHANNELS + 1, 7 * N_CHANNELS + 2
MU0 = 4e-7 * math.pi
FLUID_KEYS = ("K_T40", "b_T", "K_prime", "gamma", "air_fraction", "polytropic_n")

# offsets into the flat parameter vector (the order of :func:`parameter_vectors`); per system: 2
# entries, per channel: 4. The fluid sits at 5-10, the offsets numba_reference's _beta reads.
T_PIL, PS_PIL, X_STOP = 0, 2, 4
PR_PIL, RHO_PIL, NU_PIL, PS_SYS, PR_SYS = 11, 13, 15, 17, 19
GAP, POLE_AREA, ARM, MAG_LEN, MAG_AREA, B_R, H_C, B_MIN = range(21, 29)
TURNS, R_COIL, L_COIL, CONNECTED, I_MAX = 29, 33, 37, 41, 45
A_MASS, A_J, TUBE_L, TUBE_E, TUBE_I, D1, D2, B_R_ARM, B_T_ARM = range(49, 58)
DN1, DN2, D01, D02, XF0, CDF, CD0, R_FLAP, RE_P, K_CONTACT, C_CONTACT, W_CONTACT = range(58, 106, 4)
(PISTON_D, ROD_D, S_MASS, B_VISC, F_C, F_S, V_STRIB, V_FRIC, C_V, JET, V_CH, K_STOP, C_STOP,
 STOP_W) = range(106, 120)
W_PORT, CD_PORT, LAP_PA, LAP_AT, LAP_PB, LAP_BT, EDGE_R = range(120, 134, 2)
TAU_LVDT, G_CMD, K_P, G_AMP = range(134, 138)
N_PARAMS = 138

_PILOT = ("DN1", "DN2", "D01", "D02", "xf0", "Cdf", "Cd0", "r_flapper", "Re_cr", "k_contact", "c_contact", "contact_width")
_SPOOL = ("piston_diameter", "piston_rod_diameter", "mass", "B_viscous", "F_coulomb", "F_stiction", "v_stribeck",
          "v_friction", "Cv", "jet_angle", "V_chamber", "k_stop", "c_stop", "stop_width")
_PORTS = ("w", "Cd", "lap_PA", "lap_AT", "lap_PB", "lap_BT", "edge_radius")


def _oil(p, batch):
    """Density and kinematic viscosity of each pilot circuit's oil at its temperature and mean
    pressure (computed once per parameter set, as jaxsv's ``Fluid.at``): two arrays ``batch + (2,)``."""
    fl = {f"fluid.{k}": np.broadcast_to(np.asarray(getattr(p.fluid, k), np.float64), batch)
          for k in ("rho15", "alpha_T", "K_T40", "b_T", "K_prime", "gamma", "air_fraction", "polytropic_n",
                    "walther_A", "walther_B", "alpha_p")}
    rho, nu = np.empty(batch + (N_SYSTEMS,)), np.empty(batch + (N_SYSTEMS,))
    for idx in np.ndindex(batch):
        fluid = Fluid({k: float(v[idx]) for k, v in fl.items()})
        for n, sup in enumerate((p.pilot_supply1, p.pilot_supply2)):
            T = float(np.asarray(sup.temperature)[idx])
            pm = 0.5 * float(np.asarray(sup.pressure)[idx] + np.asarray(sup.return_pressure)[idx])
            rho[idx + (n,)], nu[idx + (n,)] = fluid.rho(T, pm), fluid.nu(T, pm)
    return rho, nu


def parameter_vectors(p) -> np.ndarray:
    """Flat parameter vector(s) of a DREHSV parameter set, ``(138,)``, or ``(n, 138)`` for a batch
    built with ``jax.vmap`` (every leaf with a leading batch axis)."""
    batch = np.shape(p.supply1.temperature)
    arr = lambda v: np.broadcast_to(np.asarray(v, np.float64), batch)
    per = lambda sections, name: np.stack([arr(getattr(q, name)) for q in sections], axis=-1)
    pilots, ports = (p.pilot_1, p.pilot_2, p.pilot_3, p.pilot_4), (p.ports_1, p.ports_2)
    pilot_supplies, supplies = (p.pilot_supply1, p.pilot_supply2), (p.supply1, p.supply2)
    m, c, a, s, lp = p.magnet, p.coils, p.armature, p.spool, p.loop
    rho, nu = _oil(p, batch)
    leaves = (per(pilot_supplies, "temperature"), per(pilot_supplies, "pressure"), s.x_stop,
              *(getattr(p.fluid, k) for k in FLUID_KEYS),
              per(pilot_supplies, "return_pressure"), rho, nu, per(supplies, "pressure"), per(supplies, "return_pressure"),
              m.gap, m.pole_area, m.arm, m.magnet_length, m.magnet_area, m.B_remanent, m.H_coercive, m.B_minimum,
              c.turns, c.R, c.L, c.connected, c.i_max,
              a.mass, a.J, a.tube_length, a.E, a.I, a.d1, a.d2, a.b_r, a.b_t,
              *(per(pilots, k) for k in _PILOT), *(getattr(s, k) for k in _SPOOL), *(per(ports, k) for k in _PORTS),
              lp.tau_lvdt, lp.command_gain, lp.Kp, lp.amp_gain)
    out = np.concatenate([np.reshape(np.asarray(v, np.float64), batch + (-1,)) for v in leaves], axis=-1)
    assert out.shape[-1] == N_PARAMS, out.shape
    return out


def _channels(P, first):
    """The per-channel entries ``first .. first + 3`` of parameter vector(s) ``P``."""
    return P[..., first:first + N_CHANNELS]


def _pilot_pressure(P, first):
    """A per-system pilot entry (supply or return pressure) spread to the four channels."""
    return P[..., [first + n for n in CHANNEL_SYSTEM]]


def state_scales(P: np.ndarray) -> np.ndarray:
    """Typical magnitude of each state for parameter vector(s) ``P``: currents i_max; theta
    x_f0 / d_2, omega theta at 500 Hz; x_g x_f0, v_g at 2 kHz; chambers the pilot supply; x_v
    the travel, v_v at 100 Hz; the LVDT channels the travel (jaxsv's ``DrehsvValve.scales``)."""
    xf0 = _channels(P, XF0)
    theta = xf0 / P[..., D2, None]
    Pp = _pilot_pressure(P, PS_PIL)
    x = P[..., X_STOP, None]
    return np.concatenate([_channels(P, I_MAX), theta, theta * 2.0 * np.pi * 500.0, xf0, xf0 * 2.0 * np.pi * 2000.0, Pp, Pp,
                           x, x * 2.0 * np.pi * 100.0, np.repeat(x, N_CHANNELS, axis=-1)], axis=-1)


def rest_state(P: np.ndarray) -> np.ndarray:
    """The bench unit at rest (flapper centred, spool at the null, LVDTs at zero), each piston
    chamber at its bridge's turbulent balance C_d0 A_0 sqrt(Ps - P) = C_df pi D_N x_f0 sqrt(P - Pr)."""
    Ps, Pr = _pilot_pressure(P, PS_PIL), _pilot_pressure(P, PR_PIL)

    def side(d0, dn):
        k2 = (_channels(P, CD0) * _channels(P, d0) ** 2 / 4.0 / (_channels(P, CDF) * _channels(P, dn) * _channels(P, XF0))) ** 2
        return (Ps * k2 + Pr) / (1.0 + k2)

    zero = np.zeros(np.shape(Ps))
    return np.concatenate([zero] * 5 + [side(D01, DN1), side(D02, DN2), zero[..., :2], zero], axis=-1)


@numba.njit(cache=True, nogil=True)
def rhs(x, command, P, d):
    """dx/dt of the 34 states into ``d`` at the bench command ``command`` [A]."""
    xv, vv = x[S_XV], x[S_VV]
    # magnetic circuit (eqs. 1, 4, magnet reluctance kept): R_0 = l_g / (mu_0 A_g),
    # mu_p = (B_ri - B_mi) / |H_mc|, E_0 = l_p B_ri / mu_p, R_m = l_p / (mu_p A_p)
    gap, arm = P[GAP], P[ARM]
    R0 = gap / (MU0 * P[POLE_AREA])
    mu_p = (P[B_R] - P[B_MIN]) / abs(P[H_C])
    E0 = P[MAG_LEN] * P[B_R] / mu_p
    Rm = P[MAG_LEN] / (mu_p * P[MAG_AREA])
    phi_g = E0 / (2.0 * (Rm + R0))
    EI, Lt, d1, d2 = P[TUBE_E] * P[TUBE_I], P[TUBE_L], P[D1], P[D2]
    # pistons (eq. 10): A_P = pi/4 (d_p^2 - d_r^2); chambers V_1,2 = V_0 +- A_P x_v
    A_P = math.pi / 4.0 * (P[PISTON_D] ** 2 - P[ROD_D] ** 2)
    V1, V2 = P[V_CH] + A_P * xv, P[V_CH] - A_P * xv
    pilot_force = 0.0
    for k in range(N_CHANNELS):
        sysk = CHANNEL_SYSTEM[k]
        i, th, om, xg, vg = x[S_I + k], x[S_TH + k], x[S_OM + k], x[S_XG + k], x[S_VG + k]
        P1, P2, y = x[S_P1 + k], x[S_P2 + k], x[S_Y + k]
        # LVDT (tau dy/dt = x_v - y) and controller: e = G_cmd c - y, u = G_amp i_max tanh(K_p e / i_max)
        d[S_Y + k] = (xv - y) / P[TAU_LVDT]
        i_max = P[I_MAX + k]
        u = P[G_AMP] * i_max * math.tanh(P[K_P] * (P[G_CMD] * command - y) / i_max)
        # coil (Merritt's coil equation): L di/dt = c (u - K_b omega) - R i, K_b = K_t = 2 (l / l_g) N phi_g
        N = P[TURNS + k]
        d[S_I + k] = (P[CONNECTED + k] * (u - 2.0 * (arm / gap) * N * phi_g * om) - P[R_COIL + k] * i) / P[L_COIL + k]
        # gap fluxes (eqs. 2-3 by Cramer's rule) and torque (eq. 5) at the control MMF N i
        rr = arm * th / gap
        R1, R2 = R0 * (1.0 - rr), R0 * (1.0 + rr)
        det = -(Rm + R1) * R2 - (Rm + R2) * R1
        phi13 = (-R2 * E0 - (Rm + R2) * N * i) / det
        phi24 = ((Rm + R1) * N * i - R1 * E0) / det
        T_d = arm / (MU0 * P[POLE_AREA]) * (phi13 * phi13 - phi24 * phi24)
        # flapper x_f = x_g + d_2 theta between the nozzles; gaps x_1,2 = x_f0 -+ x_f floored smoothly
        xf, vf = xg + d2 * th, vg + d2 * om
        xf0, Cdf, DNa, DNb, wc = P[XF0 + k], P[CDF + k], P[DN1 + k], P[DN2 + k], P[W_CONTACT + k]
        x1, x2 = _ramp(xf0 - xf, wc), _ramp(xf0 + xf, wc)
        # jet forces (P_i - P_r) pi D_N^2 / 4 (1 + 16 C_df^2 x_i^2 / D_N^2) and the nozzle contact stops (F_L of eq. 7)
        Pr = P[PR_PIL + sysk]
        F1 = (P1 - Pr) * math.pi * DNa**2 / 4.0 * (1.0 + 16.0 * Cdf**2 * x1**2 / DNa**2)
        F2 = (P2 - Pr) * math.pi * DNb**2 / 4.0 * (1.0 + 16.0 * Cdf**2 * x2**2 / DNb**2)
        F_L = F2 - F1 + _stop(xf, vf, xf0, P[K_CONTACT + k], P[C_CONTACT + k], wc)
        # spring tube (eq. 6) at x_t = x_g + d_1 theta, armature motion (eq. 8 with the d_1 F_tube moment)
        xt = xg + d1 * th
        F_tube = EI * (12.0 * xt / Lt**3 - 6.0 * th / Lt**2)
        tau_tube = EI * (-6.0 * xt / Lt**2 + 4.0 * th / Lt)
        d[S_TH + k] = om
        d[S_OM + k] = (T_d - P[B_R_ARM] * om - (tau_tube + d1 * F_tube) + d2 * F_L) / P[A_J]
        d[S_XG + k] = vg
        d[S_VG + k] = (-P[B_T_ARM] * vg - F_tube + F_L) / P[A_MASS]
        # pilot bridge: upstream orifices and nozzle curtains (annulus pi D_N x, hydraulic diameter 2 x)
        Ps, rho, nu, Re, Cd0 = P[PS_PIL + sysk], P[RHO_PIL + sysk], P[NU_PIL + sysk], P[RE_P + k], P[CD0 + k]
        Da, Db = P[D01 + k], P[D02 + k]
        Q_in1 = _orifice(Cd0, math.pi * Da**2 / 4.0, Da, Ps - P1, rho, nu, Re)
        Q_in2 = _orifice(Cd0, math.pi * Db**2 / 4.0, Db, Ps - P2, rho, nu, Re)
        Q_n1 = _orifice(Cdf, math.pi * DNa * x1, 2.0 * x1, P1 - Pr, rho, nu, Re)
        Q_n2 = _orifice(Cdf, math.pi * DNb * x2, 2.0 * x2, P2 - Pr, rho, nu, Re)
        # piston chambers (Merritt's continuity): dP/dt = beta(P) / V (Q_in - Q_out - dV/dt)
        T = P[T_PIL + sysk]
        d[S_P1 + k] = _beta(P1, P, T) / V1 * (Q_in1 - Q_n1 - A_P * vv)
        d[S_P2 + k] = _beta(P2, P, T) / V2 * (Q_in2 - Q_n2 + A_P * vv)
        pilot_force += A_P * (P1 - P2)
    # steady flow force of both systems' edges (eq. 17): -sum 2 C_d C_v cos(theta) s w h_open |dp|_smooth,
    # openings (x_v - lap_PA, -x_v - lap_AT, -x_v - lap_PB, x_v - lap_BT) rounded over the edge radius,
    # drops (Ps - P_A, P_A - Pr, Ps - P_B, P_B - Pr) with P_A = P_B = (Ps + Pr) / 2 at no load
    F_flow = 0.0
    for n in range(N_SYSTEMS):
        Ps, Pr = P[PS_SYS + n], P[PR_SYS + n]
        half = 0.5 * (Ps + Pr)
        k_ff = 2.0 * P[CD_PORT + n] * P[C_V] * math.cos(P[JET]) * P[W_PORT + n]
        er = P[EDGE_R + n]
        F_flow -= k_ff * (_ramp(xv - P[LAP_PA + n], er) * _sab(Ps - half) - _ramp(-xv - P[LAP_AT + n], er) * _sab(half - Pr)
                          - _ramp(-xv - P[LAP_PB + n], er) * _sab(Ps - half) + _ramp(xv - P[LAP_BT + n], er) * _sab(half - Pr))
    # spool (eq. 18): stiction-Coulomb friction -(F_c + (F_s - F_c) exp(-(v/v_s)^2)) tanh(v/v_w), end stops
    friction = -(P[F_C] + (P[F_S] - P[F_C]) * math.exp(-((vv / P[V_STRIB]) ** 2))) * math.tanh(vv / P[V_FRIC])
    F_stop = _stop(xv, vv, P[X_STOP], P[K_STOP], P[C_STOP], P[STOP_W])
    d[S_XV] = vv
    d[S_VV] = (pilot_force - P[B_VISC] * vv + F_flow + friction + F_stop) / P[S_MASS]


@numba.njit(cache=True, nogil=True)
def scaled_rhs(z, t, P, scale, command):
    """dz/dt for z = x / scale at the constant bench command ``command`` [A], in ``odeint``'s
    argument order ``(y, t, *args)``."""
    return nf.scaled(rhs, z, command, P, scale)


@numba.njit(cache=True, nogil=True)
def scaled_jacobian(z, t, P, scale, command):
    """Forward-difference Jacobian of :func:`scaled_rhs` (compiled)."""
    return nf.jacobian(rhs, z, command, P, scale)
