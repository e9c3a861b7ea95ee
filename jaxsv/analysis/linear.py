"""Linearisation by automatic differentiation, state-space models and transfer functions.

``linearize(system, params, op)`` differentiates the right-hand side and the outputs at an
operating point with ``jax.jacfwd`` (exact, no finite-difference step to choose):

    dx/dt = A dx + B du,    dy = C dx + D du

with named states, inputs and outputs, in SI units. Frequency responses live in
:mod:`jaxsv.analysis.frequency`.

:func:`transfer_function` gives the polynomials ``num(s) / den(s)`` of one input-output pair
(descending powers, ``den`` monic, s in rad/s), reduced to the minimal order: modes that the
pair cannot see (for the symmetric two-stage valve, the common-mode pilot pressure P1 + P2)
cancel, which is how seed 001 arrives at its fifth-order x_s/i of eq. 17,
``(-b0 s + b1) / (s^5 + a1 s^4 + ... + a5)``. The relative degree comes from the Markov
parameters ``C A^k B``, so structurally absent numerator terms are exactly zero: 4 for the
cantilever feedback spring, 5 for a spring acting directly on the spool (seed 001).
"""

from __future__ import annotations

from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..linalg import solve
from ..program_cache import persistent_jit
from ..system import System
from .operating_point import OperatingPoint

__all__ = ["StateSpace", "linearize", "TransferFunction", "transfer_function", "char_poly"]


class StateSpace(eqx.Module):
    """A linear model ``dx/dt = A x + B u``, ``y = C x + D u`` (deviations from an operating
    point, SI units), with names and a state scaling used for well-conditioned numerics."""

    A: jnp.ndarray
    B: jnp.ndarray
    C: jnp.ndarray
    D: jnp.ndarray
    scale: jnp.ndarray
    state_names: tuple = eqx.field(static=True)
    input_names: tuple = eqx.field(static=True)
    output_names: tuple = eqx.field(static=True)
    output_units: tuple = eqx.field(static=True)
    input_units: tuple = eqx.field(static=True)

    def _index(self, names, name, what):
        if name not in names:
            raise KeyError(f"no {what} {name!r}; {what}s are {list(names)}")
        return names.index(name)

    def siso(self, input: str, output: str) -> StateSpace:
        """The single-input single-output model from ``input`` to ``output``."""
        i = self._index(self.input_names, input, "input")
        j = self._index(self.output_names, output, "output")
        return StateSpace(
            self.A, self.B[:, i : i + 1], self.C[j : j + 1, :], self.D[j : j + 1, i : i + 1], self.scale,
            self.state_names, (input,), (output,), (self.output_units[j],), (self.input_units[i],),
        )

    @property
    def scaled(self) -> tuple:
        """(A, B, C) in scaled states x / scale: the same dynamics, far better conditioned."""
        s = self.scale
        return self.A * s[None, :] / s[:, None], self.B / s[:, None], self.C * s[None, :]

    def poles(self):
        """Eigenvalues of A [rad/s]."""
        return jnp.linalg.eigvals(self.scaled[0])

    def modes(self):
        """Natural frequencies [Hz] and damping ratios of the eigenvalues, sorted by frequency."""
        lam = self.poles()
        wn = jnp.abs(lam)
        order = jnp.argsort(wn)
        return wn[order] / (2.0 * jnp.pi), -lam.real[order] / jnp.where(wn[order] > 0, wn[order], 1.0)

    def dc_gain(self):
        """Steady-state gain ``D - C A^-1 B`` (SI units; infinite with an integrator)."""
        A, B, C = self.scaled
        return self.D - C @ solve(A, B)

    def to_control(self):
        """A ``control.StateSpace`` (python-control, the optional extra ``jaxsv[control]``)."""
        try:
            import control
        except ImportError:  # pragma: no cover - depends on the optional extra
            raise ImportError("python-control is not installed: pip install 'jaxsv[control]'") from None
        return control.ss(np.asarray(self.A), np.asarray(self.B), np.asarray(self.C), np.asarray(self.D),
                          inputs=list(self.input_names), outputs=list(self.output_names), states=list(self.state_names))


def linearize(system: System, params, op: OperatingPoint, *, inputs: Sequence[str] | None = None,
              outputs: Sequence[str] | None = None, hold: Sequence[str] | None = None) -> StateSpace:
    """Linear model of ``system`` about the operating point ``op`` (see
    :func:`jaxsv.analysis.operating_point`), by forward-mode automatic differentiation.

    Args:
        inputs: input channels to keep (default: all).
        outputs: outputs to keep (default: all of ``system.output_units``).
        hold: states held at their operating-point value (their rows and columns left out);
            default ``system.held_states`` (a sticking friction contact, seed 003's
            elastoplastic state, which makes ``A`` singular otherwise: the contact point is
            wherever the spool stopped). ``system.free_integrators`` holds what
            :func:`operating_point` holds, so that the DC gain is the slope of the steady states.
    """
    hold = tuple(getattr(system, "held_states", ()) if hold is None else hold)
    unknown = [n for n in hold if n not in system.state_names]
    if unknown:
        raise KeyError(f"cannot hold unknown state(s) {unknown}; states are {list(system.state_names)}")
    inputs = tuple(system.input_names if inputs is None else inputs)
    outputs = tuple(system.output_names if outputs is None else outputs)
    bad = [n for n in inputs if n not in system.input_names] + [n for n in outputs if n not in system.output_units]
    if bad:
        raise KeyError(f"unknown input or output {bad}; inputs {list(system.input_names)}, outputs {list(system.output_names)}")
    ss = _linearize(system, params, op.x, op.u, inputs, outputs)
    if not hold:
        return ss
    keep = np.asarray([k for k, n in enumerate(ss.state_names) if n not in hold])
    return StateSpace(ss.A[keep][:, keep], ss.B[keep], ss.C[:, keep], ss.D, ss.scale[keep],
                      tuple(ss.state_names[k] for k in keep), ss.input_names, ss.output_names, ss.output_units,
                      ss.input_units)


@persistent_jit  # a second process loads it instead of tracing it (jaxsv.program_cache)
def _linearize(system, params, x0, u_op, inputs, outputs):
    u0 = jnp.stack([u_op[n] for n in inputs]) if inputs else jnp.zeros(0)

    def with_u(uv):
        u = dict(u_op)
        u.update({n: uv[k] for k, n in enumerate(inputs)})
        return u

    f = lambda x, uv: system.rhs(0.0, x, with_u(uv), params)
    g = lambda x, uv: jnp.stack([system.outputs(0.0, x, with_u(uv), params)[n] for n in outputs])
    A, B = jax.jacfwd(f, argnums=(0, 1))(x0, u0)
    C, D = jax.jacfwd(g, argnums=(0, 1))(x0, u0)
    units = system.output_units
    return StateSpace(
        A, B, C, D, jax.lax.stop_gradient(system.state_scales(params)), system.state_names, inputs, outputs,
        tuple(units[n] for n in outputs), tuple(system.input_units[n] for n in inputs),
    )


def char_poly(A):
    """Characteristic polynomial coefficients of ``A`` (descending, monic) by the
    Faddeev-LeVerrier recursion: matrix products only, so it differentiates cleanly.
    Returns (coefficients c, matrices M_k with adj(sI - A) = sum_k s^(n-1-k) M_k)."""
    n = A.shape[0]
    eye = jnp.eye(n, dtype=A.dtype)
    c = [jnp.ones((), A.dtype)]
    Ms = []
    M = jnp.zeros_like(A)
    for k in range(1, n + 1):
        M = A @ M + c[-1] * eye
        Ms.append(M)
        c.append(-jnp.trace(A @ M) / k)
    return jnp.stack(c), jnp.stack(Ms)


class TransferFunction(eqx.Module):
    """``num(s) / den(s)`` (descending powers of s in rad/s, ``den`` monic), SI units."""

    num: jnp.ndarray
    den: jnp.ndarray
    relative_degree: int = eqx.field(static=True)
    cancelled: tuple = eqx.field(static=True)  # nominal poles removed as unobservable/uncontrollable

    def __call__(self, s):
        return jnp.polyval(self.num, s) / jnp.polyval(self.den, s)

    @property
    def order(self) -> int:
        return self.den.shape[0] - 1

    @property
    def num_degree(self) -> int:
        return self.num.shape[0] - 1

    def coefficients(self) -> dict:
        """Named coefficients: ``a1 .. an`` of the monic denominator and, in seed 001's form
        ``(-b0 s + b1)`` for numerators of degree <= 1, ``b0`` and ``b1`` (``b0 = 0`` when
        the relative degree equals the order minus zero, i.e. no s term); higher-degree
        numerators are given as ``n0 .. nm`` (coefficient of s^m first)."""
        out = {f"a{k}": self.den[k] for k in range(1, self.den.shape[0])}
        if self.num_degree <= 1:
            out["b0"] = -self.num[0] if self.num_degree == 1 else jnp.zeros((), self.num.dtype)
            out["b1"] = self.num[-1]
        else:
            out.update({f"n{k}": self.num[k] for k in range(self.num.shape[0])})
        return out


def _markov_degree(A, B, C, D, tol=1e-9) -> int:
    """Relative degree from the Markov parameters of the scaled model: the first k with
    C A^(k-1) B clearly non-zero (D != 0 gives 0)."""
    A, B, C, D = (np.asarray(m) for m in (A, B, C, D))
    if abs(D.item()) > 0:
        return 0
    n = A.shape[0]
    v = B
    normA = np.linalg.norm(A, 2)
    ref = np.linalg.norm(C) * np.linalg.norm(B)
    for k in range(1, n + 1):
        if abs((C @ v).item()) > tol * ref * normA ** (k - 1):
            return k
        v = A @ v
    return n + 1


def _deflate(p, root):
    """p(s) / (s - root) by synthetic division (the remainder is dropped)."""
    out = [p[0]]
    for coef in p[1:-1]:
        out.append(coef + root * out[-1])
    return jnp.stack(out)


def transfer_function(ss: StateSpace, input: str | None = None, output: str | None = None, *,
                      structure: tuple | None = None, cancel_tol: float = 1e-7) -> TransferFunction:
    """Minimal transfer function of one input-output pair of ``ss``.

    Poles whose residue in this pair vanishes (relative ``cancel_tol``) are cancelled with the
    matching zero. The structure (which poles cancel, the relative degree) is decided on
    concrete values; to differentiate the coefficients, decide it once at the nominal point and
    pass ``structure=(tf.cancelled, tf.relative_degree)`` of that nominal result.
    """
    if input is not None or output is not None:
        ss = ss.siso(input or ss.input_names[0], output or ss.output_names[0])
    if ss.B.shape[1] != 1 or ss.C.shape[0] != 1:
        raise ValueError("transfer_function needs one input and one output: pass input= and output=")
    A, B, C = ss.scaled
    w0 = jnp.max(jnp.abs(jnp.diag(A))) + 1.0  # frequency scale [rad/s]: s = w0 * s~
    w0 = jax.lax.stop_gradient(w0)
    At = A / w0
    c, Ms = char_poly(At)
    # num~(s~) = C adj(s~ I - A~) B / w0 + D den~(s~)
    num = jnp.stack([(C @ M @ B)[0, 0] / w0 for M in Ms])
    num = jnp.concatenate([jnp.zeros(1), num]) + ss.D[0, 0] * c
    if structure is None:
        if any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(ss)):
            raise ValueError("transfer_function under jit/grad needs structure= decided on the nominal model")
        structure = _structure(np.asarray(At), np.asarray(num), np.asarray(c), w0, ss, cancel_tol)
    cancelled, rel = structure
    lam = jnp.linalg.eigvals(At)
    den_t, num_t = c, num
    for pole in cancelled:
        i = jnp.argmin(jnp.abs(lam - pole / w0))
        r = lam[i]
        den_t = _deflate(den_t.astype(jnp.complex128), r)
        num_t = _deflate(num_t.astype(jnp.complex128), r)
    den_t, num_t = den_t.real, num_t.real
    k = den_t.shape[0] - 1
    keep = k - rel  # numerator degree
    num_t = num_t[num_t.shape[0] - keep - 1 :]
    # back to s in rad/s: coefficient of s~^j is multiplied by w0^(k - j) after dividing by w0^k
    den = den_t * w0 ** jnp.arange(k + 1)
    num = num_t * w0 ** jnp.arange(k - keep, k + 1)
    return TransferFunction(num, den, rel, tuple(complex(p) for p in cancelled))


def _structure(At, num, c, w0, ss, tol):
    lam = np.linalg.eigvals(At)
    numpoly = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
    scale_at = np.abs(lam)
    mags = np.array([np.sum(np.abs(numpoly) * np.abs(z) ** np.arange(len(numpoly) - 1, -1, -1)) for z in lam])
    vals = np.abs(np.polyval(numpoly, lam))
    cancel = [complex(lam[i] * float(w0)) for i in range(len(lam)) if vals[i] <= tol * mags[i] and scale_at[i] > 0]
    A, B, C = (np.asarray(m) for m in ss.scaled)
    rel = _markov_degree(A, B, C, ss.D)
    return tuple(cancel), rel
