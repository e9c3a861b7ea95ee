"""An independent NumPy implementation of the two-stage valve equations, for scipy's
``solve_ivp``: the reference of the test suite and the baseline of the benchmarks.

It is written from the equations (seed 000 eqs. 1-14, with the components' documented
extensions: nozzle jet force, flow forces, lap and clearance leakage, smooth stops, fluid
correlations) and shares no code with jaxsv: it reads only parameter *values*, as a flat dict
``{"spool.Mv": 0.002, ...}`` (:func:`flat_values`). Agreement between the two is therefore a
check of jaxsv's assembly, not a tautology.

State order: open loop ``[current], theta, omega, x_v, v_v, P1, P2, [P_A, P_B]``; closed loop
adds ``x_p, v_p, P_A, P_B, e_p`` (the 12 states of seed 000).
"""

from __future__ import annotations

import math

import numpy as np

MU0 = 4e-7 * math.pi
P_ATM = 101325.0
T40, T15 = 273.15 + 40.0, 273.15 + 15.0


def flat_values(params) -> dict:
    """Parameter values by dotted name, as Python floats (the only thing taken from jaxsv)."""
    from jaxsv.parameters import table

    return {item.name: float(np.asarray(item.value)) for item in table(params)}


def softplus_ramp(x, w):
    return w * np.logaddexp(x / w, 0.0)


def orifice(cd, area, dh, dp, rho, nu, re_cr):
    c = 0.5 * rho * (re_cr * nu / cd) ** 2
    return cd * area * math.sqrt(2.0 / rho) * dp * dh / (dp * dp * dh**4 + c * c) ** 0.25


def stop_force(x, v, xmax, k, c, w):
    hi = softplus_ramp(x - xmax, w)
    lo = softplus_ramp(-x - xmax, w)
    whi = 1.0 / (1.0 + math.exp(-(x - xmax) / w)) if (x - xmax) / w > -700 else 0.0
    wlo = 1.0 / (1.0 + math.exp((x + xmax) / w)) if -(x + xmax) / w > -700 else 0.0
    return -k * (hi - lo) - c * v * (whi + wlo)


class Fluid:
    def __init__(self, v: dict):
        g = lambda k: v["fluid." + k]
        self.rho15, self.aT, self.K40, self.b = g("rho15"), g("alpha_T"), g("K_T40"), g("b_T")
        self.Kp, self.gamma, self.air, self.n = g("K_prime"), g("gamma"), g("air_fraction"), g("polytropic_n")
        self.A, self.B, self.ap = g("walther_A"), g("walther_B"), g("alpha_p")

    def beta(self, T, p):
        E = self.gamma * (self.K40 * math.exp(-self.b * (T - T40)) + self.Kp * p)
        pa = softplus_ramp(p + P_ATM - 5e3, 1e3) + 5e3
        num = 1.0 + self.air * (P_ATM / pa) ** (1.0 / self.n)
        den = 1.0 + self.air * P_ATM ** (1.0 / self.n) * E / (self.n * pa ** ((self.n + 1.0) / self.n))
        return E * num / den

    def rho(self, T, p):
        K0 = self.K40 * math.exp(-self.b * (T - T40))
        return self.rho15 / (1.0 + self.aT * (T - T15)) * (1.0 + self.Kp * p / K0) ** (1.0 / self.Kp)

    def nu(self, T, p):
        return (10.0 ** (10.0 ** (self.A - self.B * math.log10(T))) - 0.7) * 1e-6 * math.exp(self.ap * p)


class TwoStageReference:
    """Right-hand side of the two-stage valve in plain NumPy.

    Args:
        values: :func:`flat_values` of a parameter set.
        loop: ``"open"`` or ``"closed"`` (proportional controller, seed 000 eq. 14).
        drive: ``"voltage"`` or ``"current"`` (open loop only).
        ports: ``"pressure"`` (P_A, P_B held, load pressure ``load_pressure``) or ``"blocked"``.
        signal: function t -> drive voltage [V] / current [A] (open loop) or V_ref [V] (closed).
    """

    def __init__(self, values, loop="open", drive="voltage", ports="pressure", signal=lambda t: 0.0, load_pressure=0.0):
        self.v = dict(values)
        self.loop, self.drive, self.ports, self.signal, self.PL = loop, drive, ports, signal, load_pressure
        self.fluid = Fluid(self.v)
        v = self.v
        self.T, self.Ps, self.Pr = v["supply.temperature"], v["supply.pressure"], v["supply.return_pressure"]
        pm = 0.5 * (self.Ps + self.Pr)
        self.rho, self.nu = self.fluid.rho(self.T, pm), self.fluid.nu(self.T, pm)
        names = (["current"] if (drive == "voltage" or loop == "closed") else []) + ["theta", "omega", "x_v", "v_v", "P1", "P2"]
        if loop == "closed":
            names += ["x_p", "v_p", "P_A", "P_B", "e_p"]
        elif ports == "blocked":
            names += ["P_A", "P_B"]
        self.names = names

    def scales(self):
        v = self.v
        th = v["pilot.xf0"] / v["pilot.r_flapper"]
        s = {"current": v["torque_motor.i_rated"], "theta": th, "omega": th * 2 * math.pi * 500, "x_v": v["spool.xv_max"],
             "v_v": v["spool.xv_max"] * 2 * math.pi * 200, "P1": self.Ps, "P2": self.Ps, "P_A": self.Ps, "P_B": self.Ps,
             "x_p": v["actuator.stroke"], "v_p": v["actuator.stroke"] * 2 * math.pi * 5,
             "e_p": v["lvdt.K_lvdt"] * v["actuator.stroke"]}
        return np.array([s[n] for n in self.names])

    def initial_state(self):
        v = self.v
        def side(D0, DN):
            k2 = (v["pilot.Cd0"] * D0**2 / 4 / (v["pilot.Cdf"] * DN * v["pilot.xf0"])) ** 2
            return (self.Ps * k2 + self.Pr) / (1 + k2)
        s = dict.fromkeys(self.names, 0.0)
        s["P1"], s["P2"] = side(v["pilot.D01"], v["pilot.DN1"]), side(v["pilot.D02"], v["pilot.DN2"])
        for k in ("P_A", "P_B"):
            if k in s:
                s[k] = 0.5 * (self.Ps + self.Pr)
        return np.array([s[n] for n in self.names])

    def __call__(self, t, x):
        return self.evaluate(t, x)[0]

    def evaluate(self, t, x):
        """``(dx/dt, outputs)`` at state ``x``: the derivatives (as :meth:`__call__`) and the port
        flows ``Q_A``, ``Q_B`` and the load flow ``Q_L = (Q_A + Q_B) / 2`` [m^3/s]."""
        v, Ps, Pr, rho, nu = self.v, self.Ps, self.Pr, self.rho, self.nu
        mu = rho * nu
        s = dict(zip(self.names, x))
        beta = lambda p: self.fluid.beta(self.T, p)
        d = {}
        # ---- electronics: controller (eq. 14) and LVDT (eq. 12)
        if self.loop == "closed":
            e_g = v["controller.K_i"] * self.signal(t) - v["controller.K_p"] * s["e_p"]
            d["e_p"] = (v["lvdt.K_lvdt"] * s["x_p"] - s["e_p"]) / v["lvdt.tau"]
        else:
            e_g = self.signal(t)
        di = s["current"] if "current" in s else e_g
        th, om, xv, vv, P1, P2 = (s[k] for k in ("theta", "omega", "x_v", "v_v", "P1", "P2"))
        # ---- port pressures
        if "P_A" in s:
            PA, PB = s["P_A"], s["P_B"]
        else:
            PA, PB = 0.5 * (Ps + Pr) + 0.5 * self.PL, 0.5 * (Ps + Pr) - 0.5 * self.PL
        # ---- torque motor (Merritt four-gap motor; eq. 1)
        a, g, Ag, M0, Nc = (v["torque_motor." + k] for k in ("arm_a", "gap_g", "gap_area", "M0", "Nc"))
        Rg = g / (MU0 * Ag)
        Kt = 2 * (a / g) * Nc * M0 / (2 * Rg)
        phi1 = (M0 + Nc * di) / (2 * Rg * (1 - a * th / g))
        phi2 = (M0 - Nc * di) / (2 * Rg * (1 + a * th / g))
        Td = a / (MU0 * Ag) * (phi1**2 - phi2**2)
        if "current" in s:
            d["current"] = (e_g - 0.5 * v["torque_motor.Rc"] * di - Kt * om) / v["torque_motor.Lc"]
        # ---- pilot (flapper-nozzle)
        r, xf0, Cdf, Cd0, wc = (v["pilot." + k] for k in ("r_flapper", "xf0", "Cdf", "Cd0", "contact_width"))
        DN1, DN2, D01, D02, Re_p = (v["pilot." + k] for k in ("DN1", "DN2", "D01", "D02", "Re_cr"))
        x1, x2 = softplus_ramp(xf0 - r * th, wc), softplus_ramp(xf0 + r * th, wc)
        Qin1 = orifice(Cd0, math.pi * D01**2 / 4, D01, Ps - P1, rho, nu, Re_p)
        Qin2 = orifice(Cd0, math.pi * D02**2 / 4, D02, Ps - P2, rho, nu, Re_p)
        Qn1 = orifice(Cdf, math.pi * DN1 * x1, 2 * x1, P1 - Pr, rho, nu, Re_p)
        Qn2 = orifice(Cdf, math.pi * DN2 * x2, 2 * x2, P2 - Pr, rho, nu, Re_p)
        F1 = (P1 - Pr) * math.pi * DN1**2 / 4 * (1 + 16 * Cdf**2 * x1**2 / DN1**2)
        F2 = (P2 - Pr) * math.pi * DN2**2 / 4 * (1 + 16 * Cdf**2 * x2**2 / DN2**2)
        T_contact = r * stop_force(r * th, r * om, xf0, v["pilot.k_contact"], v["pilot.c_contact"], wc)
        # ---- feedback spring (eq. 5: K_f (x_m + x_v), x_m = (r + b) theta)
        delta = xv + v["feedback_spring.arm"] * th + v["feedback_spring.offset"]
        Kf = v["feedback_spring.Kf"]
        # ---- armature (eqs. 2-3)
        T = Td + r * (F2 - F1) + T_contact - v["feedback_spring.arm"] * Kf * delta
        d["theta"] = om
        d["omega"] = (T - v["armature.Ka"] * th - v["armature.Ba"] * om) / v["armature.Ja"]
        # ---- spool end chambers (eqs. 6-7)
        Av = math.pi * v["spool.d_spool"] ** 2 / 4
        V1, V2 = v["spool.Vv0"] + Av * xv, v["spool.Vv0"] - Av * xv
        d["P1"] = beta(P1) / V1 * (Qin1 - Qn1 - Av * vv)
        d["P2"] = beta(P2) / V2 * (Qin2 - Qn2 + Av * vv)
        # ---- metering edges (eq. 13 with laps; slit from sleeve corner to rounded spool corner
        # across the radial clearance, covered land in series, laminar-turbulent blend)
        w, Cd, cr, R, Re_s = (v["ports." + k] for k in ("w", "Cd", "c_r", "edge_radius", "Re_cr"))
        laps = [v["ports.lap_PA"], v["ports.lap_AT"], v["ports.lap_PB"], v["ports.lap_BT"]]
        h = [xv - laps[0], -xv - laps[1], -xv - laps[2], xv - laps[3]]
        dps = [Ps - PA, PA - Pr, Ps - PB, PB - Pr]
        kink = (cr + R) / 64
        Q, area = [], []
        for hi, dp in zip(h, dps):
            s_ = softplus_ramp(hi + R, kink)
            gap = math.sqrt(s_ * s_ + (cr + R) ** 2) - R
            area.append(w * gap)
            r_lam, r_turb = Re_s * mu / (4 * Cd**2 * w * gap**2), rho / (2 * (Cd * w * gap) ** 2)
            r_land = 12 * mu * softplus_ramp(-hi - R, kink) / (w * cr**3)
            Q.append(dp / (r_land + (r_lam**4 + (r_turb * dp) ** 2) ** 0.25))
        QA, QB = Q[0] - Q[1], Q[3] - Q[2]
        # ---- flow forces and spool (eqs. 4-5)
        k = 2 * Cd * v["spool.Cv"] * math.cos(v["spool.jet_angle"])
        sab = lambda z: math.sqrt(z * z + 1e6) - 1e3
        F_ss = -k * sum(sg * ar * sab(dp) for sg, ar, dp in zip((1, -1, -1, 1), area, dps))
        drop = softplus_ramp(Ps - Pr - sab(PA - PB), 1e3) + 1.0
        F_tr = -v["spool.damping_length"] * Cd * w * math.sqrt(rho * drop) * vv
        F = ((P1 - P2) * Av - v["spool.Bv"] * vv - Kf * delta - v["spool.Ks"] * xv + F_ss + F_tr
             - v["spool.F_coulomb"] * math.tanh(vv / v["spool.v_friction"])
             + stop_force(xv, vv, v["spool.xv_max"], v["spool.k_stop"], v["spool.c_stop"], v["spool.stop_width"]))
        d["x_v"], d["v_v"] = vv, F / v["spool.Mv"]
        # ---- load
        if self.loop == "closed":
            xp, vp = s["x_p"], s["v_p"]
            Ap, Cip, Cep = v["actuator.Ap"], v["actuator.Cip"], v["actuator.Cep"]
            Fst = stop_force(xp, vp, v["actuator.stroke"], v["actuator.k_stop"], v["actuator.c_stop"], v["actuator.stop_width"])
            d["x_p"] = vp
            d["v_p"] = (Ap * (PA - PB) - v["actuator.Bp"] * vp + Fst) / v["actuator.Mp"]
            d["P_A"] = beta(PA) / (v["actuator.Vp0"] + Ap * xp) * (QA - Ap * vp - Cip * (PA - PB) - Cep * PA)
            d["P_B"] = beta(PB) / (v["actuator.Vp0"] - Ap * xp) * (Ap * vp - QB + Cip * (PA - PB) - Cep * PB)
        elif self.ports == "blocked":
            Vp = v["ports.V_port"]
            d["P_A"], d["P_B"] = beta(PA) / Vp * QA, -beta(PB) / Vp * QB
        return np.array([d[n] for n in self.names]), {"Q_A": QA, "Q_B": QB, "Q_L": 0.5 * (QA + QB)}

    def scaled(self):
        """(f, z0, scale) for integrating the scaled state z = x / scale, as jaxsv does."""
        sc = self.scales()
        return (lambda t, z: self(t, z * sc) / sc), self.initial_state() / sc, sc
