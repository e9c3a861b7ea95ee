"""Geometry constraints enforced while fitting (identification.free): the transforms keep a port
no wider than the spool circumference and an orifice below its nozzle bore for every z, invert
exactly, carry the link in their Jacobian, and say when a constraint binds; and the nuisance
parameters (tares) stay out of the parameter set."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from identification.free import free_parameters
from jaxsv import parameters as P
from jaxsv.params.plausibility import CONSTRAINTS, implausible


def test_with_both_free_the_port_stays_inside_the_circumference_for_every_z(moog31):
    fp = free_parameters(moog31, ["ports.w", "spool.d_spool", "pilot.D01", "pilot.DN1"])
    assert {(fp.names[i], fp.names[j]) for i, _, j, _ in fp.constraints} == {("ports.w", "spool.d_spool"), ("pilot.D01", "pilot.DN1")}
    rng = np.random.default_rng(0)
    for z in rng.uniform(-8, 8, size=(200, 4)):
        w, d, d0, dn = np.asarray(fp.theta(jnp.asarray(z)))
        assert w <= math.pi * d * (1 + 1e-12) and d0 <= dn * (1 + 1e-12)
        np.testing.assert_allclose(fp.z(fp.theta(jnp.asarray(z))), z, rtol=1e-6, atol=1e-6)
    z0 = fp.z(fp.values(moog31))
    np.testing.assert_allclose(np.asarray(fp.theta(jnp.asarray(z0))), fp.values(moog31), rtol=1e-12)
    T = np.asarray(fp.jacobian(jnp.asarray(z0)))
    # the port's bound moves with the spool diameter: d w / d z_d > 0 (central difference agrees)
    h = 1e-6
    dw = (fp.theta(jnp.asarray(z0 + h * np.eye(4)[1]))[0] - fp.theta(jnp.asarray(z0 - h * np.eye(4)[1]))[0]) / (2 * h)
    assert T[0, 1] > 0 and T[0, 1] == pytest.approx(float(dw), rel=1e-6) and T[1, 0] == 0
    assert fp.active(z0) == []
    at_bound = z0.copy()
    at_bound[0] = 30.0  # the port as wide as the circumference allows
    (line,) = fp.active(at_bound)
    assert line.startswith("ports.w <= 3.142 spool.d_spool (a full-periphery port") and "holds ports.w at 0.01256" in line


def test_with_one_free_its_bound_is_set_by_the_fixed_one(moog31):
    fp = free_parameters(moog31, ["ports.w", "pilot.DN1"])
    k = fp.names.index("ports.w")
    assert fp.upper[k] == pytest.approx(math.pi * 0.004)  # the fixed spool's circumference, not the range's 0.2 m
    j = fp.names.index("pilot.DN1")
    assert fp.lower[j] == pytest.approx(float(P.get(moog31, "pilot.D01")))  # no nozzle narrower than the fixed orifice
    assert [(fp.names[i], side) for i, side, _ in fp.tightened] == [("ports.w", "upper"), ("pilot.DN1", "lower")]
    z = fp.z(fp.values(moog31))
    z[k] = 30.0
    assert any("holds ports.w at its upper bound 0.0125664 m" in a for a in fp.active(z))
    # a start that already breaks a constraint is refused, naming it
    wide = P.replace(moog31, "ports.w", 0.02)
    with pytest.raises(ValueError, match="breaks a geometry constraint"):
        free_parameters(wide, ["ports.w"])
    with pytest.raises(ValueError, match=r"the start breaks ports.w <= 3.142 spool.d_spool"):
        free_parameters(wide, ["ports.w", "spool.d_spool"])


def test_the_checks_after_a_fit_read_the_same_constraints(moog31):
    p = P.replace(P.replace(moog31, "ports.w", 0.05), "pilot.xf0", 1e-4)
    found = implausible(p)
    assert "port width ports.w = 50 mm exceeds the spool circumference pi d_spool = 12.6 mm (3.98x)" in found
    assert any(f.startswith("null gap pilot.xf0 = 100 um exceeds a quarter of the nozzle diameter pilot.DN1 / 4 = 87.5 um")
               for f in found)
    assert {c.name for c in CONSTRAINTS} == {"ports.w", "pilot.D01", "pilot.D02", "pilot.xf0"}


def test_a_nuisance_parameter_is_fitted_beside_but_never_written_into_the_set(moog31):
    fp = free_parameters(moog31, ["ports.w"], nuisance={"tare of flow in f.csv": (0.0, -1e-4, 1e-4, "m^3/s")})
    assert fp.names == ("ports.w", "tare of flow in f.csv") and fp.physical == (True, False)
    z = jnp.asarray([0.3, 1.0])
    p = fp.apply(moog31, z)
    assert float(P.get(p, "ports.w")) == pytest.approx(float(fp.theta(z)[0]))
    assert float(fp.nuisance(z)["tare of flow in f.csv"]) == pytest.approx(-1e-4 + 2e-4 / (1 + math.exp(-1.0)))
    np.testing.assert_allclose(fp.values(moog31), [0.0119, 0.0])
    with pytest.raises(ValueError, match="named like free parameters"):
        free_parameters(moog31, ["ports.w"], nuisance={"ports.w": (0.0, -1.0, 1.0, "m")})
