"""Shared fixtures. JAX runs in 64-bit mode for every test (jaxsv requires it). The command
line's persistent compilation cache is off in tests (in-process CLI calls would otherwise switch
it on for the rest of a worker's tests); tests/test_compile_cache.py tests it on its own folder."""

import os

os.environ["JAXSV_COMPILATION_CACHE"] = "off"

import jax  # noqa: E402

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
