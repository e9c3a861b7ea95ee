"""Fluid correlations against the tabulated values of the parameter research (fluids.md)."""

import numpy as np
import pytest

from jaxsv import fluids

C = fluids.CELSIUS


@pytest.mark.parametrize(
    "T_C, rho0, nu_cst, KT0",
    [(0.0, 879.2, 40.3, 1.653), (40.0, 849.9, 14.0, 1.300), (100.0, 809.5, 5.2, 0.907)],
)
def test_mil_h_5606_table(T_C, rho0, nu_cst, KT0):
    f = fluids.mil_h_5606(air_fraction=0.0)
    np.testing.assert_allclose(f.density(T_C + C, 0.0), rho0, rtol=2e-3)
    np.testing.assert_allclose(f.kinematic_viscosity(T_C + C, 0.0) * 1e6, nu_cst, rtol=1e-2)
    np.testing.assert_allclose(f.tangent_modulus(T_C + C, 0.0) / f.gamma * 1e-9, KT0, rtol=2e-3)


def test_bulk_modulus_rises_with_pressure_and_falls_with_air_and_heat():
    f0, f = fluids.mil_h_5606(0.0), fluids.mil_h_5606(0.005)
    T = 40.0 + C
    # gas-free: the isentropic tangent modulus; fluids.md: K_T = 1.507 GPa at 20.7 MPa
    np.testing.assert_allclose(f0.bulk_modulus(T, 20.7e6) / f0.gamma, 1.507e9, rtol=2e-3)
    assert f.bulk_modulus(T, 0.5e6) < f.bulk_modulus(T, 3.45e6) < f.bulk_modulus(T, 20.7e6)
    assert f.bulk_modulus(T, 1e6) < f0.bulk_modulus(T, 1e6)
    assert f.bulk_modulus(T + 40, 1e7) < f.bulk_modulus(T, 1e7)


def test_iso_vg_32_at_seed_001_temperature():
    f = fluids.iso_vg_32()
    np.testing.assert_allclose(f.kinematic_viscosity(40.0 + C, 0.0) * 1e6, 32.0, rtol=1e-2)
    nu32 = f.kinematic_viscosity(32.0 + C, 0.0) * 1e6
    assert 40.0 < nu32 < 50.0  # fluids.md: about 45 cSt at the seed 001 bench temperature


def test_presets_by_name():
    assert fluids.FLUIDS["10#"]().name == "MIL-H-5606"
    assert fluids.FLUIDS["ISO-VG-32"]().name == "ISO VG 32"


def test_bulk_modulus_is_the_documented_entrained_air_formula():
    """``beta = E (1 + a (p_a/p)^(1/n)) / (1 + a p_a^(1/n) E / (n p^((n+1)/n)))`` at the
    absolute pressure ``p`` (the module docstring), from near vacuum to 35 MPa and -40 to 120 C."""
    from jaxsv.physics import smooth_pos

    f = fluids.mil_h_5606(air_fraction=0.01)
    n, a, pa = f.polytropic_n, f.air_fraction, fluids.P_ATM
    for T in (C - 40.0, C + 40.0, C + 120.0):
        for p in (-0.09e6, 0.0, 1e5, 3.45e6, 20.7e6, 35e6):
            E = f.tangent_modulus(T, p)
            p_abs = smooth_pos(p + pa - fluids._P_ABS_FLOOR, 1e3) + fluids._P_ABS_FLOOR
            expected = E * (1 + a * (pa / p_abs) ** (1 / n)) / (1 + a * pa ** (1 / n) * E / (n * p_abs ** ((n + 1) / n)))
            np.testing.assert_allclose(f.bulk_modulus(T, p), expected, rtol=1e-13)
