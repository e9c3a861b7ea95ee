"""Rational transfer functions fitted to frequency-response data, and mapped back to physical
parameters: the linear route of seed 001.

Seed 001 fits "nominal models ... through the use of an equation-error method" to averaged
swept-sine responses of a Moog valve, and expresses the coefficients of its fifth-order
``x_s/i = (-b0 s + b1) / (s^5 + a1 s^4 + ... + a5)`` (eq. 17) through the physical parameters,
"so that unknown parameters can be identified from experimental data". This module does both
steps, and its result initialises the nonlinear fit:

* :func:`levy_fit`: E. C. Levy, "Complex-curve fitting", IRE Trans. Automatic Control AC-4
  (1959) 37-44. Minimises the equation error ``sum_k |v_k (N(j w_k) - H_k D(j w_k))|^2``, linear
  in the real coefficients, as one real linear least-squares problem (real and imaginary parts
  stacked, solved by SVD, never by the normal equations).
* :func:`sanathanan_koerner`: C. K. Sanathanan and J. Koerner, "Transfer function synthesis as
  a ratio of two complex polynomials", IEEE Trans. Automatic Control AC-8 (1963) 56-58. Levy's
  problem re-weighted by ``1 / |D_{i-1}(j w_k)|`` each iteration, so that the equation error
  approaches the output error ``v_k (N/D - H_k)``. Its fixed point is close to, but in general
  not exactly at, the output-error minimum (Whitfield, Int. J. Control 45 (1987)); ``refine=True``
  adds Gauss-Newton steps on the output error itself.
* :func:`physical_initialisation`: the physical parameters whose linearised model (jaxsv's
  :func:`~jaxsv.analysis.transfer_function`, structure fixed at the start so the coefficients
  differentiate) best reproduces the fitted coefficients, by a small Levenberg-Marquardt on the
  log coefficients; no time simulation. The singular values of its Jacobian say which
  parameters the coefficients cannot separate.

Conventions: frequencies in Hz at the interface, ``s`` in rad/s inside; polynomials in
descending powers of ``s`` with the denominator monic, as :class:`jaxsv.analysis.TransferFunction`.
Inside, ``s`` is scaled by ``w0`` (the geometric mean of the band edges, rad/s) and ``H`` by its
RMS magnitude: a fifth-order denominator over 1 Hz - 2 kHz has raw powers spanning 1e20.

The weights ``v_k`` are the user's ``weights`` (e.g. ``1/sigma_k``, or
:func:`coherence_weights`), divided by ``|H_k|`` when ``relative=True`` (the default), so that a
response that falls by 40 dB is fitted in relative terms across the band. ``residual`` is
``sqrt(sum |v (H_fit - H)|^2 / sum |v H|^2)``: with ``relative=True`` the weighted RMS of the
relative complex error ``|H_fit / H - 1|``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

__all__ = [
    "RationalFit",
    "SKIteration",
    "levy_fit",
    "sanathanan_koerner",
    "coherence_weights",
    "complex_response",
    "PhysicalReport",
    "physical_initialisation",
]


# --------------------------------------------------------------------------------------------
# results


class SKIteration(NamedTuple):
    """One iteration: its index (0 = Levy or the ``initial`` model), the output-error
    ``residual`` (see the module docstring) and the relative change of the scaled coefficient
    vector from the previous iteration (``nan`` for iteration 0)."""

    iteration: int
    residual: float
    change: float


@dataclasses.dataclass(frozen=True, eq=False)
class RationalFit:
    """A fitted ``H(s) = num(s) / den(s)``: descending powers of ``s`` [rad/s], ``den`` monic,
    in the units of the data (e.g. m/A).

    ``covariance`` is the linearised covariance of ``(num..., den[1:]...)`` from the output-error
    residuals (``sigma^2 (J^T J)^+``, ``sigma^2 = SSR / (2K - p)``; ``nan`` without spare
    degrees of freedom): a local, white-noise estimate, good for weighting, not a guarantee.
    """

    num: np.ndarray
    den: np.ndarray
    residual: float  # relative complex output-error RMS on the fitted data
    iterations: int  # SK iterations done (0 for a plain Levy fit)
    converged: bool
    history: tuple  # SKIteration per iteration
    method: str  # "levy" or "sanathanan-koerner"
    freq_Hz: np.ndarray  # the frequencies fitted (after the band selection)
    covariance: np.ndarray
    w0: float  # internal frequency scale [rad/s]
    fixed_dc_gain: float | None = None
    selected: int = 0  # the entry of ``history`` returned

    # -- evaluation
    def __call__(self, s):
        """``H(s)``, ``s`` in rad/s (complex)."""
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.num, s) / np.polyval(self.den, s)

    def response(self, freq_Hz):
        """``H(j 2 pi f)`` at ``freq_Hz`` [Hz]."""
        return self(2j * np.pi * np.asarray(freq_Hz, dtype=float))

    def poles(self):
        """Roots of ``den`` [rad/s]."""
        return np.roots(self.den)

    def zeros(self):
        """Roots of ``num`` [rad/s]."""
        return np.roots(np.trim_zeros(self.num, "f")) if np.any(self.num) else np.zeros(0)

    @property
    def stable(self) -> bool:
        """All poles in the open left half-plane."""
        return bool(np.all(self.poles().real < 0))

    @property
    def order(self) -> int:
        return len(self.den) - 1

    @property
    def num_order(self) -> int:
        return len(self.num) - 1

    @property
    def relative_degree(self) -> int:
        return self.order - self.num_order

    def dc_gain(self) -> float:
        """``num(0) / den(0)`` (``inf`` with a pole at the origin)."""
        return float(self.num[-1] / self.den[-1]) if self.den[-1] != 0 else math.inf

    # -- seed 001 names
    def _names(self) -> list[tuple[str, int, float]]:
        """(name, index into the coefficient vector (num..., den[1:]...), sign)."""
        m, n = self.num_order, self.order
        out = [(f"a{k}", m + k, 1.0) for k in range(1, n + 1)]
        if m <= 1:
            out += [("b0", 0, -1.0) if m == 1 else ("b0", -1, 0.0), ("b1", m, 1.0)]
        else:
            out += [(f"n{k}", k, 1.0) for k in range(m + 1)]
        return out

    def coefficients(self) -> dict:
        """Named coefficients, as :meth:`jaxsv.analysis.TransferFunction.coefficients`: ``a1 ..
        an`` of the monic denominator; for numerators of degree <= 1 seed 001's ``(-b0 s + b1)``
        (``b0 = 0`` for degree 0); otherwise ``n0 .. nm`` (coefficient of s^m first)."""
        vec = np.concatenate([self.num, self.den[1:]])
        return {name: (sign * float(vec[i]) if i >= 0 else 0.0) for name, i, sign in self._names()}

    def coefficient_covariance(self) -> tuple[tuple, np.ndarray]:
        """``(names, C)``: the covariance of :meth:`coefficients` in that order (structural
        zeros have zero rows)."""
        nm = self._names()
        T = np.zeros((len(nm), len(self.num) + len(self.den) - 1))
        for r, (_, i, sign) in enumerate(nm):
            if i >= 0:
                T[r, i] = sign
        return tuple(name for name, _, _ in nm), T @ self.covariance @ T.T

    def coefficient_std(self) -> dict:
        """Standard deviation of each named coefficient relative to its value (from
        ``covariance``)."""
        names, C = self.coefficient_covariance()
        c = self.coefficients()
        with np.errstate(divide="ignore", invalid="ignore"):
            return {k: float(np.sqrt(C[i, i]) / abs(c[k])) if c[k] != 0 else 0.0 for i, k in enumerate(names)}

    def to_transfer_function(self):
        """The same model as a :class:`jaxsv.analysis.TransferFunction` (jax arrays)."""
        import jax.numpy as jnp

        from jaxsv.analysis import TransferFunction

        return TransferFunction(jnp.asarray(self.num), jnp.asarray(self.den), self.relative_degree, ())


# --------------------------------------------------------------------------------------------
# data preparation


def coherence_weights(coherence, n_averages: int = 1, floor: float = 1e-6):
    """Weights ``1/sigma`` from the ordinary coherence ``gamma^2`` of an averaged estimate:
    the relative standard deviation of ``|H|`` is ``sqrt((1 - gamma^2) / (2 n gamma^2))``
    (Bendat and Piersol), so the weight is its inverse, up to a constant. ``floor`` bounds
    ``1 - gamma^2`` away from zero."""
    g = np.asarray(coherence, dtype=float)
    if np.any(~np.isfinite(g)) or np.any(g < 0) or np.any(g > 1):
        raise ValueError("coherence must be finite and within [0, 1]")
    return np.sqrt(2.0 * n_averages * g / np.maximum(1.0 - g, floor))


def complex_response(magnitude, phase, *, dB: bool = False, degrees: bool = False):
    """``H = |H| exp(j phase)`` from a magnitude (ratio, or dB with ``dB=True``) and a phase
    (rad, or deg with ``degrees=True``)."""
    mag = np.asarray(magnitude, dtype=float)
    ph = np.asarray(phase, dtype=float)
    if dB:
        mag = 10.0 ** (mag / 20.0)
    if degrees:
        ph = np.deg2rad(ph)
    return mag * np.exp(1j * ph)


class _Problem:
    """The scaled data and the linear parametrisation of one fit.

    Full scaled coefficient vector ``c = (bt_0..bt_m, dt_0..dt_n)`` of ``Nt(st) / Dt(st)``,
    ``st = s / w0``, ``Ht = H / g``; physical ``b_j = g bt_j w0^(n-m+j)`` and ``a_i = dt_i w0^i``
    once ``dt_0 = 1``. The constraints (the normalisation, an optional fixed DC gain) are
    ``c = T y + t0`` with ``y`` the free unknowns.
    """

    def __init__(self, freq_Hz, H, num_order, den_order, weights, band, relative, fixed_dc_gain, w0):
        if int(num_order) != num_order or int(den_order) != den_order:
            raise ValueError("num_order and den_order must be integers")
        m, n = int(num_order), int(den_order)
        if m < 0 or n < 0:
            raise ValueError(f"orders must be >= 0, got num_order={m}, den_order={n}")
        if m > n:
            raise ValueError(f"num_order ({m}) > den_order ({n}): an improper transfer function is not fitted")
        f = np.asarray(freq_Hz, dtype=float).ravel()
        h = np.asarray(H).ravel()
        if not np.iscomplexobj(h):
            raise ValueError("H must be complex (magnitude and phase): use complex_response(magnitude, phase)")
        h = h.astype(complex)
        if f.shape != h.shape:
            raise ValueError(f"freq_Hz and H differ in length ({f.size} and {h.size})")
        wts = np.ones_like(f) if weights is None else np.asarray(weights, dtype=float).ravel()
        if wts.shape != f.shape:
            raise ValueError(f"weights have {wts.size} entries for {f.size} frequencies")
        bad = ~np.isfinite(f) | ~np.isfinite(h) | ~np.isfinite(wts)
        if np.any(bad):
            raise ValueError(f"non-finite frequency, response or weight at {int(bad.sum())} point(s), first at index {int(np.argmax(bad))}")
        if np.any(f <= 0):
            raise ValueError("frequencies must be > 0 Hz")
        if np.any(wts < 0):
            raise ValueError("weights must be >= 0")
        if band is not None:
            lo, hi = band
            if not lo < hi:
                raise ValueError(f"band must be (f_min, f_max) with f_min < f_max, got {band}")
            keep = (f >= lo) & (f <= hi)
            f, h, wts = f[keep], h[keep], wts[keep]
        if relative:
            if np.any(h == 0):
                raise ValueError("relative=True needs H != 0 at every frequency")
            v = wts / np.abs(h)
        else:
            v = wts
        use = v > 0
        f, h, v = f[use], h[use], v[use]
        n_free = m + 1 + n - (fixed_dc_gain is not None)
        n_freq = np.unique(f).size
        if 2 * n_freq < n_free:
            raise ValueError(
                f"{n_freq} distinct frequencies (with positive weight, in the band) give {2 * n_freq} real equations "
                f"for {n_free} unknown coefficients (num_order={m}, den_order={n}): need at least {math.ceil(n_free / 2)}"
            )
        if fixed_dc_gain is not None:
            if not np.isfinite(fixed_dc_gain) or fixed_dc_gain == 0:
                raise ValueError("fixed_dc_gain must be finite and non-zero")
            if n == 0:
                raise ValueError("fixed_dc_gain needs den_order >= 1")
        self.m, self.n = m, n
        self.freq_Hz = f
        w = 2.0 * np.pi * f
        self.w0 = float(np.sqrt(w.min() * w.max())) if w0 is None else float(w0)
        self.g = float(np.sqrt(np.mean(np.abs(h) ** 2)))
        self.st = 1j * w / self.w0
        self.ht = h / self.g
        self.v = v
        self.H = h
        self.fixed_dc = None if fixed_dc_gain is None else float(fixed_dc_gain)
        # physical = scale * scaled, for (num..., den...)
        self.scale = np.concatenate([self.g * self.w0 ** (n - m + np.arange(m + 1.0)), self.w0 ** np.arange(n + 1.0)])
        # powers: columns of the equation error N - H D in the full scaled vector
        pw_n = self.st[:, None] ** np.arange(m, -1, -1)
        pw_d = self.st[:, None] ** np.arange(n, -1, -1)
        self.Pn, self.Pd = pw_n, pw_d
        self.M = np.concatenate([pw_n, -self.ht[:, None] * pw_d], axis=1)

    def constraints(self, monic: bool):
        """``(T, t0)`` with ``c = T y + t0``: ``dt_0 = 1`` (monic) or ``dt_n = 1`` (Levy's
        constant-term normalisation); a fixed DC gain ties ``bt_m = (K / g) dt_n``."""
        m, n = self.m, self.n
        p = m + 1 + n + 1
        fix = m + 1 if monic else p - 1  # index of the normalised denominator coefficient
        dep = m if self.fixed_dc is not None else None  # bt_m, dependent
        free = [i for i in range(p) if i != fix and i != dep]
        T = np.zeros((p, len(free)))
        for col, i in enumerate(free):
            T[i, col] = 1.0
        t0 = np.zeros(p)
        t0[fix] = 1.0
        if dep is not None:
            k = self.fixed_dc / self.g
            if fix == p - 1:
                t0[dep] = k
            else:
                T[dep, free.index(p - 1)] = k
        return T, t0

    def solve(self, extra_weight, monic: bool):
        """The weighted Levy problem: ``min || diag(v extra) M (T y + t0) ||``; returns the full
        scaled vector normalised to ``dt_0 = 1`` and the numerical rank."""
        T, t0 = self.constraints(monic)
        wv = self.v * extra_weight
        A = (wv[:, None] * self.M) @ T
        b = -(wv * (self.M @ t0))
        Ar = np.concatenate([A.real, A.imag])
        br = np.concatenate([b.real, b.imag])
        col = np.linalg.norm(Ar, axis=0)
        col = np.where(col > 0, col, 1.0)
        y, _, rank, _ = np.linalg.lstsq(Ar / col, br, rcond=None)
        c = T @ (y / col) + t0
        lead = c[self.m + 1]
        if not np.isfinite(lead) or abs(lead) < 1e-12 * np.max(np.abs(c[self.m + 1 :])):
            raise ValueError("the fitted denominator has no s^n term (its leading coefficient vanishes): lower den_order or use monic=True")
        return c / lead, int(rank)

    def numerator_for(self, dt):
        """The full scaled vector with denominator ``dt`` (monic) and the numerator that
        minimises the output error for it (linear least squares)."""
        m = self.m
        D = self.Pd @ dt
        if np.any(D == 0):
            raise ValueError("the initial denominator vanishes at a data frequency")
        A = (self.v / D)[:, None] * self.Pn
        b = self.v * self.ht
        if self.fixed_dc is not None:
            bm = self.fixed_dc / self.g * dt[-1]
            b = b - A[:, m] * bm
            A = A[:, :m]
        Ar, br = np.concatenate([A.real, A.imag]), np.concatenate([b.real, b.imag])
        num = np.linalg.lstsq(Ar, br, rcond=None)[0] if A.shape[1] else np.zeros(0)
        if self.fixed_dc is not None:
            num = np.append(num, bm)
        return np.concatenate([num, dt])

    def model(self, c):
        return (self.Pn @ c[: self.m + 1]) / (self.Pd @ c[self.m + 1 :])

    def residual(self, c) -> float:
        e = self.v * (self.model(c) - self.ht)
        return float(np.sqrt(np.sum(np.abs(e) ** 2) / np.sum(np.abs(self.v * self.ht) ** 2)))

    def oe_jacobian(self, c):
        """Output-error residuals (real, stacked) and their Jacobian in the free monic
        unknowns ``y`` (``c = T y + t0``)."""
        T, _ = self.constraints(True)
        D = self.Pd @ c[self.m + 1 :]
        Hm = (self.Pn @ c[: self.m + 1]) / D
        dfull = np.concatenate([self.Pn / D[:, None], -(Hm / D)[:, None] * self.Pd], axis=1)
        J = (self.v[:, None] * dfull) @ T
        e = self.v * (Hm - self.ht)
        return np.concatenate([e.real, e.imag]), np.concatenate([J.real, J.imag])

    def refine(self, c, steps: int):
        """Levenberg-Marquardt steps on the output error, in the free monic unknowns."""
        T, t0 = self.constraints(True)
        y = np.linalg.lstsq(T, c - t0, rcond=None)[0]
        r, J = self.oe_jacobian(c)
        cost, lam = r @ r, 1e-6
        for _ in range(steps):
            col = np.linalg.norm(J, axis=0)
            col = np.where(col > 0, col, 1.0)
            Js = J / col
            A = np.concatenate([Js, np.sqrt(lam) * np.eye(Js.shape[1])])
            dy = np.linalg.lstsq(A, np.concatenate([-r, np.zeros(Js.shape[1])]), rcond=None)[0] / col
            c_new = T @ (y + dy) + t0
            r_new, J_new = self.oe_jacobian(c_new)
            if np.all(np.isfinite(r_new)) and r_new @ r_new < cost:
                y, c, r, J, lam = y + dy, c_new, r_new, J_new, max(lam / 10.0, 1e-12)
                done = cost - r @ r <= 1e-14 * cost
                cost = r @ r
                if done:
                    break
            else:
                lam *= 10.0
                if lam > 1e8:
                    break
        return c

    def result(self, c, method, history, iterations, converged, selected=0) -> RationalFit:
        m = self.m
        r, J = self.oe_jacobian(c)
        T, _ = self.constraints(True)
        dof = r.size - J.shape[1]
        if dof > 0:
            sigma2 = (r @ r) / dof
            cov_y = sigma2 * np.linalg.pinv(J.T @ J, rcond=1e-15)
            cov = T @ cov_y @ T.T
        else:
            cov = np.full((c.size, c.size), np.nan)
        S = self.scale
        cov = (S[:, None] * cov * S[None, :])[np.r_[0 : m + 1, m + 2 : c.size]][:, np.r_[0 : m + 1, m + 2 : c.size]]
        phys = c * S
        num, den = phys[: m + 1], phys[m + 1 :] / phys[m + 1]
        return RationalFit(num, den, self.residual(c), iterations, converged, tuple(history), method,
                           self.freq_Hz.copy(), cov, self.w0, self.fixed_dc, selected)


# --------------------------------------------------------------------------------------------
# the fits


def levy_fit(freq_Hz, H, num_order: int, den_order: int, *, weights=None, monic: bool = True, band=None,
             relative: bool = True, fixed_dc_gain: float | None = None, w0: float | None = None) -> RationalFit:
    """Levy's equation-error fit (Levy 1959) of ``N(s)/D(s)`` to ``H`` at ``freq_Hz``.

    Minimises ``sum_k |v_k (N(j w_k) - H_k D(j w_k))|^2`` over the real coefficients.

    Args:
        freq_Hz: frequencies [Hz], > 0.
        H: complex response at ``freq_Hz`` (output/input, any consistent units).
        num_order, den_order: degrees of N and D; ``den_order - num_order`` is the relative
            degree (seed 001 eq. 17: 1 and 5 for the cantilever spring, 0 and 5 for a spring
            on the spool).
        weights: per-frequency weights >= 0 (e.g. :func:`coherence_weights`); 0 drops a point.
        monic: normalise D by its s^n coefficient (the default), else by its constant term
            (Levy's ``1 + a1 s + ...``); the two give the same model on exact data. The result
            is monic either way.
        band: ``(f_min, f_max)`` [Hz]: fit only these frequencies.
        relative: divide the weights by ``|H_k|`` (relative error across the band).
        fixed_dc_gain: impose ``N(0)/D(0)`` [units of H] (e.g. the static gain).
        w0: internal frequency scale [rad/s] (default: geometric mean of the band edges).

    Raises:
        ValueError: non-finite data, too few frequencies for the unknowns, bad orders.
    """
    prob = _Problem(freq_Hz, H, num_order, den_order, weights, band, relative, fixed_dc_gain, w0)
    c, _ = prob.solve(np.ones_like(prob.v), monic)
    return prob.result(c, "levy", [SKIteration(0, prob.residual(c), math.nan)], 0, True)


def sanathanan_koerner(freq_Hz, H, num_order: int, den_order: int, *, iterations: int = 30, tol: float = 1e-9,
                       weights=None, initial=None, band=None, relative: bool = True,
                       fixed_dc_gain: float | None = None, refine: bool = False, w0: float | None = None) -> RationalFit:
    """Sanathanan-Koerner iterations (Sanathanan and Koerner 1963) from a Levy fit.

    Iteration ``i`` solves Levy's problem with the weights ``v_k / |D_{i-1}(j w_k)|``, so that
    the equation error tends to the output error ``v_k (N/D - H_k)``. It stops when the scaled
    coefficient vector changes by less than ``tol`` (relative 2-norm) or after ``iterations``.
    SK is not a descent method: where the data do not determine the order (poles beyond the
    band) it can settle on a worse fixed point than Levy's, so it returns the iterate with the
    smallest output-error residual (``selected``; ``history`` lists them all), never worse
    than the Levy fit.

    Args:
        freq_Hz, H, num_order, den_order, weights, band, relative, fixed_dc_gain, w0: as
            :func:`levy_fit`.
        initial: a :class:`RationalFit` or a denominator (descending, s in rad/s) to start
            from instead of the Levy fit (iteration 0: it, with its least-squares numerator).
        refine: then take Levenberg-Marquardt steps on the output error itself (SK's fixed
            point is near, not at, its minimum).

    Returns:
        A :class:`RationalFit`; ``history`` has one :class:`SKIteration` per iteration.
    """
    if iterations < 0:
        raise ValueError("iterations must be >= 0")
    prob = _Problem(freq_Hz, H, num_order, den_order, weights, band, relative, fixed_dc_gain, w0)
    n, m = prob.n, prob.m
    if initial is None:
        c, _ = prob.solve(np.ones_like(prob.v), True)
    else:
        d = np.asarray(initial.den if isinstance(initial, RationalFit) else initial, dtype=float)
        if d.shape != (n + 1,) or not np.all(np.isfinite(d)) or d[0] == 0:
            raise ValueError(f"initial must be a denominator of degree {n} (descending powers, non-zero leading term)")
        c = prob.numerator_for(d / d[0] / prob.w0 ** np.arange(n + 1.0))
    history = [SKIteration(0, prob.residual(c), math.nan)]
    iterates = [c]
    converged = False
    for i in range(1, iterations + 1):
        D = np.abs(prob.Pd @ c[m + 1 :])
        if not np.all(np.isfinite(D)) or np.any(D == 0):
            raise ValueError(f"SK iteration {i}: the previous denominator vanishes at a data frequency")
        c_new, _ = prob.solve(1.0 / D, True)
        change = float(np.linalg.norm(c_new - c) / np.linalg.norm(c_new))
        c = c_new
        history.append(SKIteration(i, prob.residual(c), change))
        iterates.append(c)
        if change < tol:
            converged = True
            break
    res = [h.residual if np.isfinite(h.residual) else math.inf for h in history]
    selected = int(np.argmin(res))
    c = iterates[selected]
    if refine:
        c = prob.refine(c, 50)
        history.append(SKIteration(len(history), prob.residual(c), math.nan))
        selected = len(history) - 1
    return prob.result(c, "sanathanan-koerner", history, len(iterates) - 1, converged or iterations == 0, selected)


# --------------------------------------------------------------------------------------------
# back to physical parameters


@dataclasses.dataclass(frozen=True, eq=False)
class PhysicalReport:
    """What :func:`physical_initialisation` found.

    ``log_residuals[c] = ln(model_c / fitted_c)`` at the solution; ``residual`` is their RMS
    over ``matched``. ``singular_values`` and ``directions`` (rows: unit vectors over ``names``
    in ``ln theta``) are the SVD of the weighted Jacobian ``d r / d ln theta`` at the solution;
    a direction with ``s <= rank_tol * s_max`` is not determined by the coefficients, and a
    parameter with more than 10 % of its weight (squared components) in such directions is
    listed in ``undetermined`` and left where it started.

    With statistical weighting (``covariance``, ``diagonal``) ``cost`` should be about ``dof``;
    far above it, the fitted coefficients disagree with the physical model by more than their
    covariance says (poles beyond the band, a wrong structure, the nonlinear null) and the
    fit's covariance understates their error. ``log_std`` is the linearised standard deviation
    of ``ln theta`` (``inf`` if undetermined), inflated by ``sqrt(cost / dof)`` when that
    exceeds 1; it is a local estimate, not a guarantee.
    """

    names: tuple
    start: dict
    values: dict
    matched: tuple
    excluded: dict  # coefficient -> reason
    fitted: dict
    model: dict
    log_residuals: dict
    residual: float
    cost: float  # ||W ln(c / c_fit)||^2 at the solution
    dof: int  # len(matched) - number of determined directions
    iterations: int
    converged: bool
    weighting: str
    singular_values: np.ndarray
    directions: np.ndarray
    column_norms: dict  # |d r / d ln theta_j|: how strongly each parameter enters
    undetermined: tuple
    combinations: tuple  # weak directions: dicts name -> component (|component| >= 0.1)
    log_std: dict | None

    def summary(self) -> str:
        lines = [f"physical initialisation: {len(self.matched)} coefficients ({', '.join(self.matched)}), "
                 f"{len(self.names)} parameters, weighting {self.weighting}, {self.iterations} LM steps, "
                 f"{'converged' if self.converged else 'NOT converged'}, rms log residual {self.residual:.3g}, "
                 f"weighted cost {self.cost:.3g} (dof {self.dof})"]
        for n in self.names:
            tag = "  (undetermined: kept at start)" if n in self.undetermined else ""
            std = "" if self.log_std is None else f"  +-{100 * self.log_std[n]:.3g} %"
            lines.append(f"  {n:32s} {self.start[n]:.6g} -> {self.values[n]:.6g}{std}{tag}")
        for k in self.matched:
            lines.append(f"  {k:6s} fitted {self.fitted[k]:.6g}  model {self.model[k]:.6g}  ln ratio {self.log_residuals[k]:+.2e}")
        for k, why in self.excluded.items():
            lines.append(f"  {k:6s} not matched: {why}")
        for comb in self.combinations:
            lines.append("  not separated: " + " ".join(f"{v:+.2f}*ln({k})" for k, v in comb.items()))
        return "\n".join(lines)


def _driven_channel(system) -> str:
    free = [n for n in system.input_names if n not in system.input_defaults]
    if len(free) != 1:
        raise ValueError(f"{type(system).__name__} has inputs {list(system.input_names)}: pass input=")
    return free[0]


def physical_initialisation(system, params, names: Sequence[str], fit, *, inputs=0.0, input: str | None = None,
                            output: str = "x_v", match: Sequence[str] | None = None, weighting: str = "auto",
                            max_steps: int = 50, xtol: float = 1e-10, rank_tol: float = 1e-6,
                            coefficient_floor: float = 1e-9):
    """Physical parameters whose linearised transfer function matches fitted coefficients.

    Solves ``min_z || W ln(c(theta(z)) / c_fit) ||^2`` with ``theta_j = theta0_j exp(z_j)``
    (``theta0`` from ``params``, kept inside each parameter's bounds) by Levenberg-Marquardt,
    where ``c(theta)`` are the seed 001 coefficients (``a1..an, b0, b1``) of the minimal
    ``output/input`` transfer function of ``system`` linearised at its operating point under
    ``inputs`` (:func:`jaxsv.analysis.operating_point`, :func:`~jaxsv.analysis.linearize`,
    :func:`~jaxsv.analysis.transfer_function` with the structure decided once at ``params``).
    The Jacobian is exact (``jax.jacfwd``); no time simulation.

    Limits: the fifth-order x_v/i of seed 001 has 7 coefficients, so at most 7 parameter
    combinations are determined, fewer where the band hides a coefficient (b0, from a zero
    near 1 MHz, is poorly known from bench data: statistical weighting discounts it); many
    physical parameters enter only in combinations (e.g. a torque-motor gain with the turns);
    with bench data whose magnitude is relative (no absolute gain) match only ``a1..an``. The
    null linearisation is not the bench's large-amplitude response (see README, stepped sine):
    the result is an initialisation for the nonlinear fit, not its replacement.

    Args:
        system, params: a jaxsv system and the starting parameter set.
        names: dotted parameter names to adjust (non-zero starting values).
        fit: a :class:`RationalFit` or a mapping coefficient name -> value.
        inputs: constant inputs of the operating point (SI).
        input, output: the transfer function's channel (default: the system's one driven
            channel) and output.
        match: coefficient names to match (default: all that are non-zero in both).
        weighting: ``"covariance"`` (whiten the log coefficients by the fit's covariance),
            ``"diagonal"`` (by its relative standard deviations), ``"equal"``, or ``"auto"``
            (covariance if the fit has one, else equal).
        max_steps, xtol: LM limits (``xtol`` on the largest step in ``ln theta``).
        rank_tol: relative singular-value threshold for undetermined directions.
        coefficient_floor: relative standard deviation added to every coefficient's.

    Returns:
        ``(params, report)``: the parameter set with the found values and a :class:`PhysicalReport`.
    """
    import jax
    import jax.numpy as jnp

    from jaxsv import parameters as P
    from jaxsv.analysis import linearize, operating_point, transfer_function

    names = list(names)
    if not names:
        raise ValueError("give at least one parameter name")
    if len(set(names)) != len(names):
        raise ValueError(f"repeated parameter names in {names}")
    input = _driven_channel(system) if input is None else input
    theta0 = np.array([float(np.asarray(P.get(params, n))) for n in names])
    zero = [n for n, v in zip(names, theta0) if v <= 0]
    if zero:
        raise ValueError(f"parameters {zero} start at a value <= 0: they are fitted in ln(theta / theta0) and need a positive start")
    bounds = [P.info(params, n).bounds for n in names]
    with np.errstate(divide="ignore"):
        z_lo = np.array([np.log(lo / t) if lo > 0 else -np.inf for (lo, _), t in zip(bounds, theta0)])
        z_hi = np.array([np.log(hi / t) if np.isfinite(hi) else np.inf for (_, hi), t in zip(bounds, theta0)])

    op0 = operating_point(system, params, inputs)
    tf0 = transfer_function(linearize(system, params, op0, inputs=[input], outputs=[output]))
    structure = (tf0.cancelled, tf0.relative_degree)
    c0 = {k: float(v) for k, v in tf0.coefficients().items()}

    if isinstance(fit, RationalFit):
        cf = fit.coefficients()
    elif isinstance(fit, Mapping):
        cf = {k: float(v) for k, v in fit.items()}
    else:
        raise TypeError("fit must be a RationalFit or a mapping of coefficient names to values")
    if set(cf) != set(c0) and match is None:
        raise ValueError(
            f"the fitted coefficients {sorted(cf)} are not those of the model's {output}/{input} transfer function "
            f"at the start, {sorted(c0)} (order {tf0.order}, numerator degree {tf0.num_degree}): fit with "
            f"den_order={tf0.order}, num_order={tf0.num_degree}, or pass match="
        )
    excluded = {}
    if match is None:
        match = []
        for k in c0:
            if cf[k] == 0 and c0[k] == 0:
                continue  # structural zero
            if cf[k] == 0 or c0[k] == 0:
                excluded[k] = f"zero in the {'fit' if cf[k] == 0 else 'model'} only (fitted {cf[k]:.4g}, model {c0[k]:.4g})"
            elif np.sign(cf[k]) != np.sign(c0[k]):
                excluded[k] = f"sign differs (fitted {cf[k]:.4g}, model at start {c0[k]:.4g})"
            else:
                match.append(k)
    else:
        match = list(match)
        bad = [k for k in match if k not in c0 or k not in cf]
        if bad:
            raise ValueError(f"cannot match {bad}: model coefficients {sorted(c0)}, fitted {sorted(cf)}")
        sign = [k for k in match if cf[k] == 0 or np.sign(cf[k]) != np.sign(c0[k])]
        if sign:
            raise ValueError(f"coefficients {sign} are zero or differ in sign between fit and model: ln ratios undefined")
    if not match:
        raise ValueError("no coefficient to match")
    target = np.array([cf[k] for k in match])

    # weights on ln c
    if weighting == "auto":
        weighting = "covariance" if isinstance(fit, RationalFit) and np.all(np.isfinite(fit.covariance)) else "equal"
    if weighting in ("covariance", "diagonal"):
        if not isinstance(fit, RationalFit) or not np.all(np.isfinite(fit.covariance)):
            raise ValueError(f"weighting={weighting!r} needs a RationalFit with a finite covariance")
        cn, C = fit.coefficient_covariance()
        idx = [cn.index(k) for k in match]
        Cl = C[np.ix_(idx, idx)] / np.outer(target, target) + coefficient_floor**2 * np.eye(len(match))
        if weighting == "diagonal":
            Cl = np.diag(np.diag(Cl))
        W = np.linalg.inv(np.linalg.cholesky(Cl))  # r = W ln(c / c_fit): unit covariance
    elif weighting == "equal":
        W = np.eye(len(match))
    else:
        raise ValueError(f"weighting must be 'auto', 'covariance', 'diagonal' or 'equal', got {weighting!r}")

    x0 = op0.x
    th0 = jnp.asarray(theta0)
    ln_target = jnp.asarray(np.log(np.abs(target)))
    Wj = jnp.asarray(W)

    def model_coefficients(z):
        p = params
        for k, n in enumerate(names):
            p = P.replace(p, n, th0[k] * jnp.exp(z[k]))
        op = operating_point(system, p, inputs, x0=x0, throw=False)
        tf = transfer_function(linearize(system, p, op, inputs=[input], outputs=[output]), structure=structure)
        c = tf.coefficients()
        return jnp.stack([c[k] for k in match]), op.ok

    def residual(z):
        c, _ = model_coefficients(z)
        return Wj @ (jnp.log(jnp.abs(c)) - ln_target)

    @jax.jit
    def evaluate(z):
        c, ok = model_coefficients(z)
        return residual(z), jax.jacfwd(residual)(z), c, ok

    def ev(z):
        r, J, c, ok = evaluate(jnp.asarray(z))
        return np.asarray(r), np.asarray(J), np.asarray(c), bool(ok)

    z = np.zeros(len(names))
    r, J, c, ok = ev(z)
    if not ok or not np.all(np.isfinite(r)):
        raise ValueError("the model has no operating point (or finite coefficients) at the starting parameters")
    cost = float(r @ r)
    lam = 1e-3 * max(float(np.max(np.sum(J * J, axis=0))), 1e-30)
    converged, steps = False, 0
    for steps in range(1, max_steps + 1):  # noqa: B007
        p_ = J.shape[1]
        A = np.concatenate([J, np.sqrt(lam) * np.eye(p_)])
        dz = np.linalg.lstsq(A, np.concatenate([-r, np.zeros(p_)]), rcond=None)[0]
        big = np.max(np.abs(dz))
        if big > 1.0:  # at most a factor e per step
            dz = dz / big
        z_new = np.clip(z + dz, z_lo, z_hi)
        r_new, J_new, c_new, ok_new = ev(z_new)
        if ok_new and np.all(np.isfinite(r_new)) and float(r_new @ r_new) <= cost:
            small = np.max(np.abs(z_new - z)) <= xtol or cost - float(r_new @ r_new) <= 1e-15 * max(cost, 1e-300)
            z, r, J, c, cost = z_new, r_new, J_new, c_new, float(r_new @ r_new)
            lam = max(lam / 5.0, 1e-15)
            if small or cost == 0.0:
                converged = True
                break
        else:
            lam *= 10.0
            if lam > 1e15:
                break

    # identifiability at the solution
    U_, s, Vt = np.linalg.svd(J, full_matrices=True)
    sv = np.zeros(len(names))
    sv[: s.size] = s
    smax = sv.max() if sv.size else 0.0
    weak = sv <= rank_tol * smax if smax > 0 else np.ones_like(sv, bool)
    share = np.sum(Vt[weak] ** 2, axis=0) if np.any(weak) else np.zeros(len(names))
    undetermined = tuple(n for n, sh in zip(names, share) if sh > 0.1)
    combos = tuple({names[j]: float(v[j]) for j in range(len(names)) if abs(v[j]) >= 0.1} for v in Vt[weak])
    rank = int(np.sum(~weak))
    dof = len(match) - rank
    log_std = None
    if weighting in ("covariance", "diagonal"):
        inflate = math.sqrt(max(1.0, cost / dof)) if dof > 0 else 1.0
        cov_z = np.linalg.pinv(J.T @ J, rcond=rank_tol**2)
        log_std = {n: (math.inf if n in undetermined else inflate * float(np.sqrt(max(cov_z[j, j], 0.0))))
                   for j, n in enumerate(names)}

    values = np.clip(theta0 * np.exp(z), [lo for lo, _ in bounds], [hi for _, hi in bounds])
    out = params
    for n, v in zip(names, values):
        out = P.replace(out, n, float(v))
    lr = np.log(np.abs(c / target))
    for k, ck in zip(match, c):
        if np.sign(ck) != np.sign(cf[k]):
            excluded[k] = f"matched in magnitude but the sign differs at the solution (model {ck:.4g})"
    report = PhysicalReport(
        names=tuple(names), start=dict(zip(names, theta0.tolist())), values=dict(zip(names, values.tolist())),
        matched=tuple(match), excluded=excluded, fitted={k: cf[k] for k in match},
        model={k: float(v) for k, v in zip(match, c)}, log_residuals={k: float(v) for k, v in zip(match, lr)},
        residual=float(np.sqrt(np.mean(lr**2))), cost=cost, dof=dof, iterations=steps, converged=converged, weighting=weighting,
        singular_values=sv, directions=Vt, column_norms={n: float(np.linalg.norm(J[:, j])) for j, n in enumerate(names)},
        undetermined=undetermined, combinations=combos, log_std=log_std,
    )
    return out, report
