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

from . import components as components
from . import family as family
from . import faults as faults
from . import fluids as fluids
from . import parameters as parameters
from . import parts as parts
from . import physics as physics
from . import signals as signals
from . import units as units
from . import valves as valves
from .family import Family as Family
from .family import families as families
from .family import get_family as get_family
from .faults import apply_fault as apply_fault
from .faults import apply_faults as apply_faults
from .faults import list_faults as list_faults
from .parameters import ParameterError as ParameterError
from .params import available as available_params
from .params import load_params as load_params
from .params import read_param_file as read_param_file
from .params import save_params as save_params
from .simulate import SimulationError as SimulationError
from .simulate import SimulationResult as SimulationResult
from .simulate import SolverSettings as SolverSettings
from .simulate import simulate as simulate
from .simulate import simulate_batch as simulate_batch
from .system import System as System
from .systems import ActuatorLoad as ActuatorLoad
from .systems import BlockedPorts as BlockedPorts
from .systems import ClosedLoop as ClosedLoop
from .systems import OpenLoop as OpenLoop
from .systems import PressureLoad as PressureLoad
from .valves import TwoStageParams as TwoStageParams
from .valves import TwoStageValve as TwoStageValve

__version__ = "0.1.0"

__all__ = [
    "components", "family", "faults", "fluids", "parameters", "parts", "physics", "signals", "units", "valves",
    "Family", "families", "get_family",
    "apply_fault", "apply_faults", "list_faults", "available_params", "load_params", "read_param_file",
    "save_params", "ParameterError", "SimulationError", "SimulationResult", "SolverSettings", "simulate",
    "simulate_batch", "System", "ActuatorLoad", "BlockedPorts", "ClosedLoop", "OpenLoop", "PressureLoad",
    "TwoStageParams", "TwoStageValve",
]
