"""jaxsv: differentiable simulation of electro-hydraulic servovalves in JAX.

Quick start::

    import jax
    jax.config.update("jax_enable_x64", True)   # jaxsv computes in float64
    import jaxsv

    p = jaxsv.load_params("moog31")
    system = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="voltage"))
    res = jaxsv.simulate(system, p, jaxsv.signals.Step(2.5), jnp.linspace(0, 0.02, 201))
    res["x_v"]      # spool position [m]

Layers (data flows one way): :mod:`~jaxsv.parameters` and :mod:`~jaxsv.fluids` ->
:mod:`~jaxsv.physics` -> :mod:`~jaxsv.components` -> :mod:`~jaxsv.valves` ->
:mod:`~jaxsv.systems` -> :mod:`~jaxsv.simulate`; :mod:`~jaxsv.parts` defines the part
interfaces every valve family implements, :mod:`~jaxsv.family` the family records the generic
layers read; :mod:`~jaxsv.faults` transforms parameter sets; :mod:`~jaxsv.signals` drives inputs.
"""

from . import xla_options
from .lazy import lazy_package

xla_options.apply()  # before JAX's first computation: XLA reads XLA_FLAGS once (jaxsv/xla_options.py)

# names load on first use, so that a command which needs no JAX (``jaxsv inspect``) starts
# without importing it: ``import jaxsv`` costs milliseconds
lazy_package(__name__, {
    "Family": ("family", "Family"),
    "families": ("family", "families"),
    "get_family": ("family", "get_family"),
    "apply_fault": ("faults", "apply_fault"),
    "apply_faults": ("faults", "apply_faults"),
    "list_faults": ("faults", "list_faults"),
    "ParameterError": ("parameters", "ParameterError"),
    "available_params": ("params", "available"),
    "load_params": ("params", "load_params"),
    "read_param_file": ("params", "read_param_file"),
    "save_params": ("params", "save_params"),
    "SimulationError": ("simulate", "SimulationError"),
    "SimulationResult": ("simulate", "SimulationResult"),
    "SolverSettings": ("simulate", "SolverSettings"),
    "simulate": ("simulate", "simulate"),
    "simulate_batch": ("simulate", "simulate_batch"),
    "System": ("system", "System"),
    "ActuatorLoad": ("systems", "ActuatorLoad"),
    "BlockedPorts": ("systems", "BlockedPorts"),
    "ClosedLoop": ("systems", "ClosedLoop"),
    "OpenLoop": ("systems", "OpenLoop"),
    "PressureLoad": ("systems", "PressureLoad"),
    "TwoStageParams": ("valves", "TwoStageParams"),
    "TwoStageValve": ("valves", "TwoStageValve"),
}, submodules=("components", "family", "faults", "fluids", "parameters", "parts", "physics", "signals", "units", "valves"))

__version__ = "0.1.0"

__all__ = [
    "components", "family", "faults", "fluids", "parameters", "parts", "physics", "signals", "units", "valves",
    "Family", "families", "get_family",
    "apply_fault", "apply_faults", "list_faults", "available_params", "load_params", "read_param_file",
    "save_params", "ParameterError", "SimulationError", "SimulationResult", "SolverSettings", "simulate",
    "simulate_batch", "System", "ActuatorLoad", "BlockedPorts", "ClosedLoop", "OpenLoop", "PressureLoad",
    "TwoStageParams", "TwoStageValve",
]
