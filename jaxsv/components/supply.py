"""Hydraulic supply conditions of a test: oil temperature, supply and return pressure."""

from __future__ import annotations

import jax.numpy as jnp

from ..parameters import Section, parameter

__all__ = ["Supply"]


class Supply(Section):
    """Operating conditions: the axes of a temperature x pressure envelope."""

    temperature: jnp.ndarray = parameter("K", (200.0, 450.0), "oil temperature")
    pressure: jnp.ndarray = parameter("Pa", (1e5, 1e8), "supply pressure P_s (gauge)")
    return_pressure: jnp.ndarray = parameter("Pa", (0.0, 1e7), "return pressure P_r (gauge)")
