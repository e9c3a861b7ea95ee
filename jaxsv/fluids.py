"""Hydraulic fluids: density, effective bulk modulus and viscosity against temperature and
pressure.

One :class:`Fluid` is shared by every component of a valve (STYLE: one fluid object). Its
coefficients are parameters like any other (so an envelope can vary them and a fit can estimate
the entrained-air fraction); its methods are the correlations. Temperatures are in kelvin and
pressures are gauge pressures in Pa, as everywhere inside jaxsv.

Correlations (forms of Merritt ch. 2 and of Blackburn, Reethof & Shearer ch. 2-3, as collected
in ``shared/reference/params/fluids.md``):

* density: thermal expansion times the Murnaghan compression law consistent with the bulk
  modulus below, ``rho = rho15 / (1 + alpha_T (T - 15 C)) * (1 + K' p / K_T0(T))^(1/K')``;
* liquid tangent bulk modulus: ``K_T = K_T40 exp(-b (T - 40 C)) + K' p``, isentropic
  ``K_S = gamma K_T`` (servo transients are fast: Merritt recommends the adiabatic value);
* entrained air: the mixture formula documented for the Simscape "Hydraulic Fluid" block,
  ``beta = E (1 + a (p_a/p)^(1/n)) / (1 + a p_a^(1/n) E / (n p^((n+1)/n)))`` at absolute
  pressure ``p``;
* kinematic viscosity: Walther / ASTM D341, ``log10 log10(nu_cSt + 0.7) = A - B log10(T_K)``,
  times ``exp(alpha_p p)`` for pressure.

Presets: :func:`mil_h_5606` (also the Chinese 10# aviation hydraulic oil of seed 002, YH-10, an
equivalent) and :func:`iso_vg_32` (mineral HLP 32, e.g. the Mobil DTE Light of seed 001).
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from .parameters import Section, parameter
from .physics import smooth_pos

__all__ = ["Fluid", "OilState", "mil_h_5606", "iso_vg_32", "FLUIDS", "P_ATM", "CELSIUS"]

P_ATM = 101325.0  # Pa, atmospheric pressure (gauge zero)
CELSIUS = 273.15  # K at 0 degC
_P_ABS_FLOOR = 5e3  # Pa absolute; the air law is evaluated no lower (cavitation is not modelled)


class Fluid(Section):
    """Property correlations of one hydraulic fluid (see the module docstring for the forms)."""

    rho15: jnp.ndarray = parameter("kg/m^3", (600.0, 1300.0), "density at 15 C and 0 Pa gauge")
    alpha_T: jnp.ndarray = parameter("1/K", (0.0, 2e-3), "volumetric thermal expansion coefficient")
    K_T40: jnp.ndarray = parameter("Pa", (3e8, 4e9), "isothermal tangent bulk modulus of the liquid at 40 C, 0 Pa")
    b_T: jnp.ndarray = parameter("1/K", (0.0, 0.03), "temperature coefficient of the bulk modulus")
    K_prime: jnp.ndarray = parameter("1", (0.0, 20.0), "pressure derivative of the tangent bulk modulus")
    gamma: jnp.ndarray = parameter("1", (1.0, 1.4), "ratio of isentropic to isothermal bulk modulus")
    air_fraction: jnp.ndarray = parameter("1", (0.0, 0.2), "entrained (undissolved) air volume fraction at atmospheric pressure")
    polytropic_n: jnp.ndarray = parameter("1", (1.0, 1.4), "polytropic index of the entrained air")
    walther_A: jnp.ndarray = parameter("1", (3.0, 15.0), "Walther (ASTM D341) viscosity constant A")
    walther_B: jnp.ndarray = parameter("1", (1.0, 6.0), "Walther (ASTM D341) viscosity constant B (T in K)")
    alpha_p: jnp.ndarray = parameter("1/Pa", (0.0, 5e-8), "viscosity-pressure coefficient (Barus)")
    name: str = eqx.field(static=True, default="custom")

    def tangent_modulus(self, T, p):
        """Isentropic tangent bulk modulus of the gas-free liquid [Pa] at ``T`` [K], ``p`` [Pa]."""
        K_T = self.K_T40 * jnp.exp(-self.b_T * (T - (CELSIUS + 40.0))) + self.K_prime * p
        return self.gamma * K_T

    def bulk_modulus(self, T, p):
        """Effective bulk modulus [Pa] of liquid with entrained air at ``T`` [K], gauge ``p`` [Pa]."""
        E = self.tangent_modulus(T, p)
        pa = smooth_pos(p + P_ATM - _P_ABS_FLOOR, 1e3) + _P_ABS_FLOOR  # absolute, floored smoothly
        n, a = self.polytropic_n, self.air_fraction
        q = (P_ATM / pa) ** (1.0 / n)  # the air's volume fraction relative to its value at P_ATM
        # P_ATM^(1/n) / pa^((n+1)/n) = q / pa: one power instead of three
        return E * (1.0 + a * q) / (1.0 + a * q * E / (n * pa))

    def density(self, T, p):
        """Density [kg/m^3] at ``T`` [K] and gauge ``p`` [Pa]."""
        K_T0 = self.K_T40 * jnp.exp(-self.b_T * (T - (CELSIUS + 40.0)))
        thermal = self.rho15 / (1.0 + self.alpha_T * (T - (CELSIUS + 15.0)))
        kp = jnp.maximum(self.K_prime, 1e-9)
        return thermal * (1.0 + kp * p / K_T0) ** (1.0 / kp)

    def kinematic_viscosity(self, T, p):
        """Kinematic viscosity [m^2/s] at ``T`` [K] and gauge ``p`` [Pa]."""
        nu_cst = 10.0 ** (10.0 ** (self.walther_A - self.walther_B * jnp.log10(T))) - 0.7
        return nu_cst * 1e-6 * jnp.exp(self.alpha_p * p)

    def dynamic_viscosity(self, T, p):
        """Dynamic viscosity [Pa s] at ``T`` [K] and gauge ``p`` [Pa]."""
        return self.density(T, p) * self.kinematic_viscosity(T, p)

    def at(self, T, p_ref) -> OilState:
        """The fluid at temperature ``T`` [K]: density and viscosity evaluated once at the
        reference pressure ``p_ref`` [Pa] (a valve's mean circuit pressure), bulk modulus
        kept as a function of each chamber's own pressure."""
        return OilState(self, T, self.density(T, p_ref), self.kinematic_viscosity(T, p_ref))


class OilState(eqx.Module):
    """A :class:`Fluid` at one temperature, as the components use it inside a right-hand side."""

    fluid: Fluid
    T: jnp.ndarray  # K
    rho: jnp.ndarray  # kg/m^3
    nu: jnp.ndarray  # m^2/s

    @property
    def mu(self):
        """Dynamic viscosity [Pa s]."""
        return self.rho * self.nu

    def beta(self, p):
        """Effective bulk modulus [Pa] at gauge pressure ``p`` [Pa]."""
        return self.fluid.bulk_modulus(self.T, p)


def mil_h_5606(air_fraction: float = 0.005) -> Fluid:
    """MIL-PRF-5606H (NATO H-515; YH-10 "10#" aviation oil): the seed 000 and 002 fluid.

    Coefficients from ``shared/reference/params/fluids.md`` sec. 1: rho15 868 kg/m^3 (typical
    datasheet, AeroShell Fluid 41 ~872), alpha_T 8.5e-4 1/K, K_T40 1.30 GPa, b 0.006 1/K,
    K' 10, gamma 1.15 [estimates, +-15 %]; Walther fit through the typical 14.0 cSt at 40 C and
    5.2 cSt at 100 C (spec minima 13.2 / 4.90 cSt); alpha_p 1.3e-8 1/Pa [estimate]. The default
    0.5 % entrained air is the value fluids.md uses for the seed 000 envelope.
    """
    return Fluid(
        rho15=868.0, alpha_T=8.5e-4, K_T40=1.30e9, b_T=0.0060, K_prime=10.0, gamma=1.15,
        air_fraction=air_fraction, polytropic_n=1.4, walther_A=5.9752, walther_B=2.3672,
        alpha_p=1.3e-8, name="MIL-H-5606",
    )


def iso_vg_32(air_fraction: float = 0.005) -> Fluid:
    """ISO VG 32 mineral oil (HLP/HM 32; Mobil DTE Light class, the seed 001 bench fluid).

    Coefficients from ``shared/reference/params/fluids.md`` sec. 2: rho15 870 kg/m^3, Walther
    fit through 32 cSt at 40 C (ISO 3448 grade midpoint) and 5.4 cSt at 100 C (VI ~100),
    K_T40 1.45 GPa, K' 10.5 [typical / estimate]; expansion, temperature coefficient, gamma
    and alpha_p as for MIL-H-5606 except alpha_p 1.8e-8 1/Pa (mineral oils 1.5-2.0e-8).
    """
    return Fluid(
        rho15=870.0, alpha_T=8.0e-4, K_T40=1.45e9, b_T=0.0060, K_prime=10.5, gamma=1.15,
        air_fraction=air_fraction, polytropic_n=1.4, walther_A=9.5308, walther_B=3.7466,
        alpha_p=1.8e-8, name="ISO VG 32",
    )


FLUIDS = {"MIL-H-5606": mil_h_5606, "10#": mil_h_5606, "ISO-VG-32": iso_vg_32}
"""Preset fluids by name (``"10#"`` is the seed 002 aviation oil, equivalent to MIL-H-5606)."""
