"""The one interface every system offers, and the state layout that parts build it from.

A :class:`System` is pure structure (which parts, which port condition, which drive): it holds
no numbers. Numbers live in a parameter set (see :mod:`jaxsv.parameters`) passed to every
method, so one system serves a whole vmapped batch of parameter sets, and a new value never
recompiles. :func:`jaxsv.simulate` and the analysis functions know a system only through this
interface:

========================  ===============================================================
``state_names``           names of the flat state vector's entries, in order
``state_units``           their SI units
``state_scales(p)``       typical magnitudes; the solver works on ``x / scale``
``input_names``           named input channels (a system may have several: 4 coils...)
``input_units``           their SI units
``input_defaults``        channels that may be omitted, with their constant value
``default_solver``        the solver measured best for this system (a setting, not a rule)
``free_integrators``      states with no restoring force (held fixed in operating points)
``output_units``          named outputs and their SI units
``initial_state(p)``      the state at rest with all inputs at zero
``rhs(t, x, u, p)``       dx/dt, with ``u`` a dict channel -> value at time ``t``
``outputs(t, x, u, p)``   dict output name -> value
========================  ===============================================================

Larger systems are assembled from *parts* (:mod:`jaxsv.parts`: a valve, a load, a sensor, a
controller) that each own a piece of the state: a part declares ``states`` (an ordered dict
name -> :class:`State`: unit and shape, so four coil currents may be one ``(4,)`` state), and
:class:`StateLayout` concatenates the parts' states so that nobody writes an index table by
hand. The flat vector names an array state's entries ``i_coil[0]``, ``i_coil[1]``, ...; inside a
right-hand side the flat state is unpacked into a dict of named values (scalars, or arrays of
the declared shape) and the derivatives are packed back in the same order.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np

__all__ = ["System", "State", "StateLayout"]


class State(NamedTuple):
    """A part's state: its SI unit and shape (``()`` for a scalar, ``(4,)`` for four coils)."""

    unit: str
    shape: tuple[int, ...] = ()


def _entry_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """Flat names of a state's entries: ``x`` for a scalar, ``x[0]``... / ``x[0,1]``... else."""
    if shape == ():
        return [name]
    return [f"{name}[{','.join(map(str, idx))}]" for idx in np.ndindex(*shape)]


class StateLayout:
    """Ordered, unique states of several parts; packs and unpacks flat state vectors.

    Args:
        parts: one ordered mapping per part, name -> :class:`State` (or a unit string for a
            scalar state).

    Attributes:
        states: name -> :class:`State`, in order; ``units`` and ``names`` describe the *flat*
            vector (one entry per array element, see :func:`_entry_names`); ``index`` maps a
            flat name to its position and ``slices`` a state name to its slice.
    """

    def __init__(self, parts: Sequence[Mapping[str, State | str]]):
        states: dict[str, State] = {}
        for part in parts:
            for name, spec in part.items():
                if name in states:
                    raise ValueError(f"state name {name!r} is declared by two parts")
                states[name] = State(spec) if isinstance(spec, str) else State(spec.unit, tuple(spec.shape))
        self.states = states
        units: dict[str, str] = {}
        self.slices: dict[str, slice] = {}
        for name, st in states.items():
            entries = _entry_names(name, st.shape)
            self.slices[name] = slice(len(units), len(units) + len(entries))
            units.update({e: st.unit for e in entries})
        self.units = units
        self.names = tuple(units)
        self.index = {n: i for i, n in enumerate(self.names)}

    def entries(self, name: str) -> tuple[str, ...]:
        """Flat names of state ``name`` (itself for a scalar)."""
        return self.names[self.slices[name]]

    def unpack(self, x) -> dict:
        """Flat state vector -> dict name -> value (a scalar, or an array of the state's shape)."""
        return {n: x[self.slices[n].start] if st.shape == () else x[self.slices[n]].reshape(st.shape)
                for n, st in self.states.items()}

    def pack(self, values: Mapping) -> jnp.ndarray:
        """Dict with exactly the layout's state names -> flat float64 vector in layout order;
        each value is broadcast to its state's shape (a scalar scale serves four coils)."""
        missing = [n for n in self.states if n not in values]
        extra = [n for n in values if n not in self.states]
        if missing or extra:
            raise ValueError(f"state dict mismatch: missing {missing}, unexpected {extra}")
        if all(st.shape == () for st in self.states.values()):
            return jnp.stack([jnp.asarray(values[n], dtype=jnp.float64) for n in self.states])
        return jnp.concatenate([jnp.broadcast_to(jnp.asarray(values[n], dtype=jnp.float64), st.shape).reshape(-1)
                                for n, st in self.states.items()])


class System(eqx.Module):
    """Abstract base of every simulatable system (see the module docstring)."""

    @property
    @abc.abstractmethod
    def state_units(self) -> dict[str, str]:
        """Ordered dict state name -> SI unit."""

    @property
    def state_names(self) -> tuple[str, ...]:
        return tuple(self.state_units)

    @property
    @abc.abstractmethod
    def input_units(self) -> dict[str, str]:
        """Ordered dict input channel -> SI unit."""

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(self.input_units)

    @property
    def input_defaults(self) -> dict[str, float]:
        """Channels that may be left out of the inputs, with the constant they then take."""
        return {}

    @property
    @abc.abstractmethod
    def output_units(self) -> dict[str, str]:
        """Ordered dict output name -> SI unit."""

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(self.output_units)

    @property
    def default_solver(self) -> str:
        """The solver :func:`jaxsv.simulate` uses unless told otherwise (chosen by measurement)."""
        return "tsit5"

    @property
    def fit_solver(self) -> str | None:
        """The solver fits use at their tight tolerances (``None``: :attr:`default_solver`)."""
        return None

    @property
    def fit_adjoint(self) -> str:
        """How fits and diagnoses differentiate its solves (a :class:`jaxsv.SolverSettings` adjoint)."""
        return "forward"

    @property
    def free_integrators(self) -> tuple[str, ...]:
        """States that integrate without restoring force (a free ram in open loop): they have
        no unique steady state, so operating points hold them fixed."""
        return ()

    @property
    def held_states(self) -> tuple[str, ...]:
        """States that linearisations hold at their operating-point value as well (a sticking
        friction contact: its small-signal model would be a contact spring that a sliding
        bench test never sees, with a singular mode where the contact point lies);
        :func:`jaxsv.analysis.linearize` leaves them out by default."""
        return ()

    def check_params(self, params) -> None:
        """Raise ``TypeError`` if ``params`` is not a parameter set this system can use."""

    @abc.abstractmethod
    def state_scales(self, params) -> jnp.ndarray:
        """Typical magnitude of each state [state units], all > 0."""

    @abc.abstractmethod
    def initial_state(self, params) -> jnp.ndarray:
        """State at rest with every input at zero [state units]."""

    @abc.abstractmethod
    def rhs(self, t, x, u: Mapping, params) -> jnp.ndarray:
        """State derivative dx/dt at time ``t`` [s] with input values ``u``."""

    @abc.abstractmethod
    def outputs(self, t, x, u: Mapping, params) -> dict:
        """Named outputs at time ``t``."""
