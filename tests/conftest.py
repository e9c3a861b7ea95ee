"""Shared fixtures. JAX runs in 64-bit mode for every test (jaxsv requires it)."""

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

import jaxsv  # noqa: E402


@pytest.fixture(scope="session")
def moog31():
    return jaxsv.load_params("moog31")


@pytest.fixture(scope="session")
def open_loop():
    """Voltage-driven valve on open ports (seed 000 Figs. 2, 5, 7)."""
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="voltage"))


@pytest.fixture(scope="session")
def closed_loop():
    """The 12-state servo actuator of seed 000."""
    return jaxsv.ClosedLoop(jaxsv.TwoStageValve())


@pytest.fixture(scope="session")
def step_times():
    return jnp.linspace(0.0, 0.02, 201)
