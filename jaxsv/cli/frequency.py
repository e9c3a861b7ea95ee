"""``jaxsv bode`` and ``jaxsv envelope``: linearised frequency responses, alone or over a grid."""

from __future__ import annotations

import argparse

import numpy as np

from .common import (
    PSI,
    Failed,
    InputError,
    add_conditions,
    add_params_and_faults,
    add_system_options,
    at_least,
    build_system,
    check_outputs,
    deprecated,
    finite_float,
    load_faulted,
    note,
    positive_float,
    positive_int,
    step,
)

_AT_UNIT = {"A": "mA", "V": "V"}


def _add_frequency_options(p, output_default: str):
    p.add_argument("--output-var", default=None, metavar="NAME",
                   help=f"response output (x_v, Q_L, P_L, x_p, ...) [{output_default}]")
    p.add_argument("--at", type=finite_float, default=0.0, metavar="VALUE",
                   help="constant drive input of the operating point, in mA (current), V (voltage) or V (reference) [0: the null]")
    p.add_argument("--f-min-Hz", type=positive_float, default=1.0, help="lowest frequency [1]")
    p.add_argument("--f-max-Hz", type=positive_float, default=2000.0, help="highest frequency [2000]")
    p.add_argument("--points", type=at_least(2), default=200, help="log-spaced frequencies [200]")
    p.add_argument("--output", required=True, metavar="CSV", help="CSV file to write (never overwritten without --overwrite)")
    p.add_argument("--plot", metavar="PNG", help="also write a plot (.png, .pdf or .svg)")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")


def _axis(text: str, what: str):
    """``LO:HI:N`` -> N values (LO may be negative: -10:50:3)."""
    try:
        lo, hi, n = text.split(":")
        lo, hi, n = float(lo), float(hi), int(n)
    except ValueError:
        raise InputError(f"{what} {text!r}: write LO:HI:N, e.g. 0:100:11") from None
    if n < 1 or (n > 1 and not hi > lo):
        raise InputError(f"{what} {text!r}: need N >= 1 and HI > LO")
    return np.linspace(lo, hi, n)


def add_parser(sub) -> dict:
    b = sub.add_parser(
        "bode", help="linearised frequency response (Bode data, bandwidths, modes) of a valve or loop",
        description="Solve the operating point, linearise by automatic differentiation and write the Bode data "
        "of one input-output pair (magnitude relative to the steady-state gain, unwrapped phase, absolute gain), "
        "with the -3 dB and -90 deg bandwidths, every -3 dB crossing, the resonance peak, the natural frequencies "
        "and damping of the modes and, for the closed loop, the gain and phase margins. A singular linearisation "
        "(no steady-state gain, as with a broken feedback spring) exits with status 1; an unstable one is warned of.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  jaxsv bode --params moog31 --output-var x_v --output bode.csv --plot bode.png",
    )
    add_params_and_faults(b)
    add_conditions(b)
    add_system_options(b)
    _add_frequency_options(b, "x_v in open loop, x_p in closed loop")

    e = sub.add_parser(
        "envelope", help="frequency-response envelope over a temperature x supply-pressure (or any) grid",
        description="Compute the linearised frequency response at every point of a grid of operating conditions "
        "(seed 000 Fig. 4: 0-100 C x 500-3000 psi) as one vmapped (and, with several devices, sharded) "
        "computation, and write the envelope: min and max magnitude and phase per frequency around the "
        "nominal curve, with the range of both bandwidths.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  jaxsv envelope --params moog31 --temperature-C -10:100:12 --supply-pressure-psi 500:3000:11 \\\n"
        "      --output envelope.csv --plot envelope.png\n"
        "  other axes: --axis spool.Bv=0.5:2:5 (SI units) or --axis fault:nozzle_clog_left=0:0.3:4",
    )
    add_params_and_faults(e)
    add_system_options(e)
    _add_frequency_options(e, "x_v in open loop, x_p in closed loop")
    e.add_argument("--temperature-C", dest="temperature_axis", metavar="LO:HI:N", help="oil temperature axis [degC]")
    g = e.add_mutually_exclusive_group()
    g.add_argument("--supply-pressure-MPa", dest="supply_axis_MPa", metavar="LO:HI:N", help="supply pressure axis [MPa]")
    g.add_argument("--supply-pressure-psi", dest="supply_axis_psi", metavar="LO:HI:N", help="supply pressure axis [psi]")
    deprecated(g, "--supply-MPa", "--supply-pressure-MPa", "supply_axis_MPa")
    deprecated(g, "--supply-psi", "--supply-pressure-psi", "supply_axis_psi")
    e.add_argument("--axis", action="append", default=[], metavar="NAME=LO:HI:N",
                   help="any parameter (dotted name, SI units) or fault:NAME (its unit) as a grid axis (repeatable)")
    e.add_argument("--chunk", type=positive_int, default=500, help="grid points per compiled call (progress and memory) [500]")
    e.add_argument("--points-output", metavar="CSV", help="also write every grid point's bandwidths")
    return {"bode": run_bode, "envelope": run_envelope}


def _prepare(a, extra_files=None):
    if not a.f_max_Hz > a.f_min_Hz:
        raise InputError("need --f-min-Hz < --f-max-Hz")
    check_outputs({"--output": (a.output, "csv"), "--plot": (a.plot, "plot"), **(extra_files or {})}, overwrite=a.overwrite)
    params = load_faulted(a)
    system, channel, unit, const = build_system(a)
    at = a.at * 1e-3 if unit == "A" else a.at
    output = a.output_var or ("x_p" if a.system == "closed-loop" else "x_v")
    if output not in system.output_units:
        raise InputError(f"--output-var {output!r}: outputs are {', '.join(system.output_units)}")
    freqs = np.logspace(np.log10(a.f_min_Hz), np.log10(a.f_max_Hz), a.points)
    return params, system, channel, {channel: at, **const}, output, freqs


def _crossings(f, y, level):
    """Every frequency where ``y`` crosses ``level`` (interpolated on log f)."""
    s = np.sign(y - level)
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0]
    lf = np.log(f)
    return [float(np.exp(lf[i] + (level - y[i]) * (lf[i + 1] - lf[i]) / (y[i + 1] - y[i]))) for i in idx]


def _check_linearisation(ss, at_text):
    """Refuse a singular linearisation (no steady-state gain) and warn of an unstable one."""
    lam = np.asarray(ss.poles())
    wn, zeta = (np.asarray(v) for v in ss.modes())
    big = float(np.max(np.abs(lam))) if lam.size else 1.0
    if lam.size and float(np.min(np.abs(lam))) < 1e-9 * big:
        raise Failed(f"the linearisation at {at_text} is singular: a mode at 0 Hz, so no steady-state gain and no "
                     "bandwidth (a state without restoring force, e.g. a broken feedback spring); 'jaxsv datasheet' "
                     "refuses the same valve")
    unstable = [(w, z) for w, z in zip(wn, zeta) if z < 0]
    if unstable:
        note(f"warning: the linearisation at {at_text} is unstable (mode{'s' if len(unstable) > 1 else ''} "
             + ", ".join(f"{w:.0f} Hz / damping {z:.2f}" for w, z in unstable)
             + "): the operating point is not a stable steady state and the response below does not decay")
    return wn, zeta


def _margins(system, params, ss, f):
    """Gain margin [dB] and its frequency, phase margin [deg] and its frequency of the loop
    e_g = K_i V_ref - K_p C(s) e_p broken at the LVDT (seed 000 eq. 14; with the PID
    C = 1 + K_I/s + K_D s/(1 + tau_D s), the reference path R = 1 + K_I/s): from the closed
    loop's T = e_p/V_ref, L = K_p C T / (K_i R - K_p C T)."""
    from ..analysis import frequency_response

    c = params.controller
    s = 2j * np.pi * f
    T = np.asarray(frequency_response(ss, f, "reference", "e_p"))
    if system.controller == "PID":
        C = 1 + float(c.K_I) / s + float(c.K_D) * s / (1 + float(c.tau_D) * s)
        R = 1 + float(c.K_I) / s
    else:
        C = R = np.ones_like(s)
    L = float(c.K_p) * C * T / (float(c.K_i) * R - float(c.K_p) * C * T)
    mag, ph = 20 * np.log10(np.abs(L)), np.rad2deg(np.unwrap(np.angle(L)))
    ph -= 360.0 * np.round(ph[0] / 360.0)
    f180 = _crossings(f, ph, -180.0)
    fc = _crossings(f, mag, 0.0)
    gm = (-float(np.interp(np.log(f180[0]), np.log(f), mag)), f180[0]) if f180 else (np.inf, np.nan)
    pm = (180.0 + float(np.interp(np.log(fc[0]), np.log(f), ph)), fc[0]) if fc else (np.inf, np.nan)
    return gm, pm


def run_bode(a) -> int:
    import jax.numpy as jnp

    from .. import io, units
    from ..analysis import bode, linearize, operating_point, servo_metrics
    from ..analysis.static import rated_current

    params, system, channel, inputs, output, freqs = _prepare(a)
    at_unit = _AT_UNIT[system.input_units[channel]]
    at_text = f"{channel} = {a.at:g} {at_unit}"
    if channel == "current" and abs(a.at) > float(rated_current(params)) * 1e3:
        note(f"warning: {at_text} is {abs(a.at) / (float(rated_current(params)) * 1e3):.3g} x the rated current")
    with step(f"solving the operating point at {at_text} and linearising (compiling takes 10-30 s the first time)"):
        op = operating_point(system, params, inputs)
        outs = list(dict.fromkeys([output, "e_p"])) if a.system == "closed-loop" else [output]
        ss = linearize(system, params, op, inputs=[channel], outputs=outs)
        wn, zeta = _check_linearisation(ss, at_text)
        pair = ss.siso(channel, output)
        bd = bode(pair, jnp.asarray(freqs))
        m = servo_metrics(pair)
        dense = np.logspace(0.0, 4.3, 2000)
        dense_db = np.asarray(bode(pair, jnp.asarray(dense)).magnitude_dB)
        margins = _margins(system, params, ss, dense) if a.system == "closed-loop" else None
    si = f"{system.output_units[output]}/{system.input_units[channel]}"
    gain = np.abs(np.asarray(bd.gain0)) * 10 ** (np.asarray(bd.magnitude_dB) / 20)
    io.write_csv(a.output, {"freq_Hz": freqs, "magnitude_dB": bd.magnitude_dB, "phase_deg": bd.phase_deg,
                            units.header("gain", si): gain}, overwrite=a.overwrite)
    gain0, bench = _bench_gain(output, system, channel, float(m.gain0))
    cross = _crossings(dense, dense_db, -3.0)
    bw3, bw90 = float(m.bandwidth_3dB_Hz), float(m.bandwidth_90deg_Hz)
    print(f"{output}/{channel} of {params.name} ({a.system}) at the operating point {at_text}:")
    print(f"  steady-state gain     {gain0:.6g} {bench}")
    print(f"  -3 dB bandwidth       {bw3:.2f} Hz (the first frequency where the magnitude falls 3 dB below the "
          "steady-state gain)")
    if len(cross) > 1:
        k = int(np.argmin(dense_db[: np.searchsorted(dense, cross[-1]) + 1]))
        print(f"    the magnitude is not monotone: it crosses -3 dB at {', '.join(f'{c:.1f}' for c in cross)} Hz "
              f"(down to {dense_db[k]:.2f} dB at {dense[k]:.0f} Hz); the last crossing is {cross[-1]:.2f} Hz")
    print(f"  -90 deg bandwidth     {bw90:.2f} Hz")
    print(f"  resonance peak        {float(m.resonance_peak_dB):.2f} dB" + (f" at {float(m.resonance_Hz):.1f} Hz" if float(m.resonance_peak_dB) > 0 else ""))
    print("  modes (natural frequency, damping):", ", ".join(f"{float(w):.0f} Hz/{float(z):.2f}" for w, z in zip(wn, zeta)))
    if margins is not None:
        (gm, f180), (pm, fc) = margins
        print(f"  gain margin           {gm:.2f} dB at {f180:.1f} Hz (loop broken at the LVDT)" if np.isfinite(gm)
              else "  gain margin           infinite (the loop phase never reaches -180 deg)")
        print(f"  phase margin          {pm:.2f} deg at {fc:.1f} Hz" if np.isfinite(pm)
              else "  phase margin          infinite (the loop gain stays below 1)")
    print(f"wrote {a.output}")
    if a.plot:
        from .. import plotting  # matplotlib: 1 s of imports, only for a plot

        marks = {f"-3 dB {bw3:.0f} Hz": bw3, f"-90 deg {bw90:.0f} Hz": bw90}
        marks.update({f"-3 dB {c:.0f} Hz": c for c in cross[1:]})
        plotting.plot_bode([(freqs, np.asarray(bd.magnitude_dB), np.asarray(bd.phase_deg), "")], a.plot, overwrite=a.overwrite,
                           title=f"{params.name}: {output}/{channel}, {a.system}, at {at_text}", marks=marks,
                           gain=(gain0, bench))
        print(f"wrote {a.plot}")
    return 0


def _bench_gain(output, system, channel, g0):
    """The steady-state gain in bench units (mm/mA, L/min/mA ...)."""
    from ..io import display_unit
    from ..units import from_si

    out_si, in_si = system.output_units[output], system.input_units[channel]
    out_u, in_u = display_unit(output, out_si), _AT_UNIT[in_si]
    value = float(from_si(g0, out_u)) / float(from_si(1.0, in_u)) if out_u != out_si or in_u != in_si else g0
    return value, f"{out_u}/{in_u}"


def run_envelope(a) -> int:
    from .. import io
    from ..analysis import frequency_envelope
    from ..batching import ProgressPrinter
    from ..family import get_family

    params, system, channel, inputs, output, freqs = _prepare(a, {"--points-output": (a.points_output, "csv")})
    axes, shown = {}, []
    supply = get_family(params).power_circuit().supply  # the family's power supply section
    if a.temperature_axis:
        axes[f"{supply}.temperature"] = _axis(a.temperature_axis, "--temperature-C") + 273.15
        shown.append(("oil temperature", axes[f"{supply}.temperature"] - 273.15, "C"))
    for text, factor, unit, opt in ((a.supply_axis_MPa, 1e6, "MPa", "--supply-pressure-MPa"),
                                    (a.supply_axis_psi, PSI, "psi", "--supply-pressure-psi")):
        if text:
            axes[f"{supply}.pressure"] = _axis(text, opt) * factor
            shown.append(("supply pressure", axes[f"{supply}.pressure"] / factor, unit))
    for text in a.axis:
        name, eq, spec = text.partition("=")
        if not eq:
            raise InputError(f"--axis {text!r}: write NAME=LO:HI:N")
        axes[name.strip()] = _axis(spec, f"--axis {name.strip()}")
        shown.append((name.strip(), axes[name.strip()], ""))
    if not axes:
        raise InputError("no grid axis: give --temperature-C, --supply-pressure-MPa/-psi or --axis")
    n = int(np.prod([len(v) for v in axes.values()]))
    with step(f"linearising at {n} grid points (compiling takes 10-30 s the first time)"):
        env = frequency_envelope(system, params, axes, input=channel, output=output, freq_Hz=freqs, inputs=inputs,
                                 chunk_size=a.chunk, progress=ProgressPrinter(f"envelope ({n} points)") if n > a.chunk else None)
    io.write_csv(a.output, {
        "freq_Hz": env.freq_Hz, "magnitude_min_dB": env.magnitude_min_dB, "magnitude_max_dB": env.magnitude_max_dB,
        "magnitude_nominal_dB": env.nominal.magnitude_dB, "phase_min_deg": env.phase_min_deg,
        "phase_max_deg": env.phase_max_deg, "phase_nominal_deg": env.nominal.phase_deg}, overwrite=a.overwrite)
    grid = ", ".join(f"{name} {v.min():g} to {v.max():g}{' ' + u if u else ''} ({len(v)})" for name, v, u in shown)
    bw = [f"-3 dB bandwidth {env.bandwidth_3dB_Hz[0]:.1f} to {env.bandwidth_3dB_Hz[1]:.1f} Hz "
          f"(nominal {float(env.nominal.metrics.bandwidth_3dB_Hz):.1f})",
          f"-90 deg bandwidth {env.bandwidth_90deg_Hz[0]:.1f} to {env.bandwidth_90deg_Hz[1]:.1f} Hz "
          f"(nominal {float(env.nominal.metrics.bandwidth_90deg_Hz):.1f})"]
    print(f"{output}/{channel} of {params.name} over {grid}: {n - env.n_failed}/{n} points solved")
    for line in bw:
        print(f"  {line}")
    print(f"wrote {a.output}")
    if a.points_output:
        grids = np.meshgrid(*env.axes.values(), indexing="ij")
        cols = {k.replace(".", "_"): g.ravel() for k, g in zip(env.axes, grids)}
        cols.update({"bandwidth_3dB_Hz": np.asarray(env.points.metrics.bandwidth_3dB_Hz).ravel(),
                     "bandwidth_90deg_Hz": np.asarray(env.points.metrics.bandwidth_90deg_Hz).ravel(),
                     "ok": np.asarray(env.points.ok).ravel().astype(float)})
        io.write_csv(a.points_output, cols, overwrite=a.overwrite)
        print(f"wrote {a.points_output}")
    if a.plot:
        from .. import plotting

        plotting.plot_envelope(env, a.plot, overwrite=a.overwrite, title=f"{params.name}: {output}/{channel} envelope",
                               notes=[f"grid: {grid}", f"{n - env.n_failed}/{n} points solved"] + bw)
        print(f"wrote {a.plot}")
    return 0
