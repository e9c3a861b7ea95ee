"""``jaxsv bode`` and ``jaxsv envelope``: linearised frequency responses, alone or over a grid."""

from __future__ import annotations

import argparse

import numpy as np

from .common import InputError, add_params_and_faults, add_system_options, build_system, load_faulted

_PSI = 6894.757293168361


def _add_frequency_options(p, output_default: str):
    p.add_argument("--output-var", default=None, metavar="NAME",
                   help=f"response output (x_v, Q_L, P_L, x_p, ...) [{output_default}]")
    p.add_argument("--at", type=float, default=0.0, metavar="VALUE",
                   help="constant drive input of the operating point, in mA (current), V (voltage) or V (reference) [0: the null]")
    p.add_argument("--f-min-Hz", type=float, default=1.0, help="lowest frequency [1]")
    p.add_argument("--f-max-Hz", type=float, default=2000.0, help="highest frequency [2000]")
    p.add_argument("--points", type=int, default=200, help="log-spaced frequencies [200]")
    p.add_argument("--output", required=True, metavar="CSV", help="CSV file to write (never overwritten without --overwrite)")
    p.add_argument("--plot", metavar="PNG", help="also write a plot")
    p.add_argument("--overwrite", action="store_true", help="replace existing output files")


def _axis(text: str):
    """``LO:HI:N`` -> N values."""
    try:
        lo, hi, n = text.split(":")
        lo, hi, n = float(lo), float(hi), int(n)
    except ValueError:
        raise InputError(f"grid axis {text!r}: write LO:HI:N, e.g. 0:100:11") from None
    if n < 1 or (n > 1 and not hi > lo):
        raise InputError(f"grid axis {text!r}: need N >= 1 and HI > LO")
    return np.linspace(lo, hi, n)


def add_parser(sub) -> dict:
    b = sub.add_parser(
        "bode", help="linearised frequency response (Bode data, bandwidths, modes) of a valve or loop",
        description="Solve the operating point, linearise by automatic differentiation and write the Bode data "
        "of one input-output pair (magnitude relative to the steady-state gain, unwrapped phase), with the -3 dB "
        "and -90 deg bandwidths, the resonance peak and the natural frequencies and damping of the modes.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  jaxsv bode --params moog31 --drive current --output-var x_v --output bode.csv --plot bode.png",
    )
    add_params_and_faults(b)
    add_system_options(b)
    _add_frequency_options(b, "x_v in open loop, x_p in closed loop")

    e = sub.add_parser(
        "envelope", help="frequency-response envelope over a temperature x supply-pressure (or any) grid",
        description="Compute the linearised frequency response at every point of a grid of operating conditions "
        "(seed 000 Fig. 4: 0-100 C x 500-3000 psi) as one vmapped (and, with several devices, sharded) "
        "computation, and write the envelope: min and max magnitude and phase per frequency around the "
        "nominal curve, with the range of both bandwidths.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  jaxsv envelope --params moog31 --temperature-C 0:100:11 --supply-psi 500:3000:11 \\\n"
        "      --output envelope.csv --plot envelope.png\n"
        "  other axes: --axis spool.Bv=0.5:2:5 (SI units) or --axis fault:nozzle_clog_left=0:0.3:4",
    )
    add_params_and_faults(e)
    add_system_options(e)
    _add_frequency_options(e, "x_v in open loop, x_p in closed loop")
    e.add_argument("--temperature-C", metavar="LO:HI:N", help="oil temperature axis [degC]")
    e.add_argument("--supply-psi", metavar="LO:HI:N", help="supply pressure axis [psi]")
    e.add_argument("--supply-MPa", metavar="LO:HI:N", help="supply pressure axis [MPa]")
    e.add_argument("--axis", action="append", default=[], metavar="NAME=LO:HI:N",
                   help="any parameter (dotted name, SI units) or fault:NAME (its unit) as a grid axis (repeatable)")
    e.add_argument("--chunk", type=int, default=500, help="grid points per compiled call (progress and memory) [500]")
    e.add_argument("--points-output", metavar="CSV", help="also write every grid point's bandwidths")
    return {"bode": run_bode, "envelope": run_envelope}


def _prepare(a):
    from .. import io

    if a.points < 2 or not a.f_max_Hz > a.f_min_Hz > 0:
        raise InputError("need --points >= 2 and 0 < --f-min-Hz < --f-max-Hz")
    io.check_writable(a.output, a.overwrite)
    if a.plot:
        io.check_writable(a.plot, a.overwrite)
    params = load_faulted(a)
    system, channel, unit, const = build_system(a)
    at = a.at * 1e-3 if unit == "A" else a.at
    output = a.output_var or ("x_p" if a.system == "closed-loop" else "x_v")
    if output not in system.output_units:
        raise InputError(f"--output-var {output!r}: outputs are {list(system.output_units)}")
    freqs = np.logspace(np.log10(a.f_min_Hz), np.log10(a.f_max_Hz), a.points)
    return params, system, channel, {channel: at, **const}, output, freqs


def run_bode(a) -> int:
    import jax.numpy as jnp

    from .. import io, plotting, units
    from ..analysis import bode, linearize, operating_point, servo_metrics

    params, system, channel, inputs, output, freqs = _prepare(a)
    op = operating_point(system, params, inputs)
    ss = linearize(system, params, op, inputs=[channel], outputs=[output])
    bd = bode(ss, jnp.asarray(freqs))
    m = servo_metrics(ss)
    si = f"{system.output_units[output]}/{system.input_units[channel]}"
    gain = np.abs(np.asarray(bd.gain0)) * 10 ** (np.asarray(bd.magnitude_dB) / 20)
    io.write_csv(a.output, {"freq_Hz": freqs, "magnitude_dB": bd.magnitude_dB, "phase_deg": bd.phase_deg,
                            units.header("gain", si): gain}, overwrite=a.overwrite)
    wn, zeta = ss.modes()
    print(f"{output}/{channel} of {params.name} ({a.system}) at the operating point {channel} = {a.at:g}:")
    print(f"  steady-state gain     {float(m.gain0):.6g} {si}")
    print(f"  -3 dB bandwidth       {float(m.bandwidth_3dB_Hz):.2f} Hz")
    print(f"  -90 deg bandwidth     {float(m.bandwidth_90deg_Hz):.2f} Hz")
    print(f"  resonance peak        {float(m.resonance_peak_dB):.2f} dB" + (f" at {float(m.resonance_Hz):.1f} Hz" if float(m.resonance_peak_dB) > 0 else ""))
    print("  modes (natural frequency, damping):", ", ".join(f"{float(w):.0f} Hz/{float(z):.2f}" for w, z in zip(wn, zeta)))
    print(f"wrote {a.output}")
    if a.plot:
        plotting.plot_bode([(freqs, np.asarray(bd.magnitude_dB), np.asarray(bd.phase_deg), "")], a.plot, overwrite=a.overwrite,
                           title=f"{params.name}: {output}/{channel}, {a.system}",
                           marks={"bw": [float(m.bandwidth_3dB_Hz), float(m.bandwidth_90deg_Hz)]})
        print(f"wrote {a.plot}")
    return 0


def run_envelope(a) -> int:
    from .. import io, plotting
    from ..analysis import frequency_envelope
    from ..batching import ProgressPrinter
    from ..family import get_family

    params, system, channel, inputs, output, freqs = _prepare(a)
    if a.points_output:
        io.check_writable(a.points_output, a.overwrite)
    axes = {}
    supply = get_family(params).power_circuit().supply
    if a.temperature_C:
        axes[f"{supply}.temperature"] = _axis(a.temperature_C) + 273.15
    if a.supply_psi and a.supply_MPa:
        raise InputError("give the supply-pressure axis once: --supply-psi or --supply-MPa")
    if a.supply_psi:
        axes[f"{supply}.pressure"] = _axis(a.supply_psi) * _PSI
    if a.supply_MPa:
        axes[f"{supply}.pressure"] = _axis(a.supply_MPa) * 1e6
    for text in a.axis:
        name, eq, spec = text.partition("=")
        if not eq:
            raise InputError(f"--axis {text!r}: write NAME=LO:HI:N")
        axes[name.strip()] = _axis(spec)
    if not axes:
        raise InputError("no grid axis: give --temperature-C, --supply-psi/--supply-MPa or --axis")
    n = int(np.prod([len(v) for v in axes.values()]))
    env = frequency_envelope(system, params, axes, input=channel, output=output, freq_Hz=freqs, inputs=inputs,
                             chunk_size=a.chunk, progress=ProgressPrinter(f"envelope ({n} points)") if n > a.chunk else None)
    io.write_csv(a.output, {
        "freq_Hz": env.freq_Hz, "magnitude_min_dB": env.magnitude_min_dB, "magnitude_max_dB": env.magnitude_max_dB,
        "magnitude_nominal_dB": env.nominal.magnitude_dB, "phase_min_deg": env.phase_min_deg,
        "phase_max_deg": env.phase_max_deg, "phase_nominal_deg": env.nominal.phase_deg}, overwrite=a.overwrite)
    print(f"{output}/{channel} of {params.name} over {' x '.join(f'{k} ({len(v)})' for k, v in axes.items())}: "
          f"{n - env.n_failed}/{n} points solved")
    print(f"  -3 dB bandwidth    {env.bandwidth_3dB_Hz[0]:.1f} to {env.bandwidth_3dB_Hz[1]:.1f} Hz (nominal {float(env.nominal.metrics.bandwidth_3dB_Hz):.1f})")
    print(f"  -90 deg bandwidth  {env.bandwidth_90deg_Hz[0]:.1f} to {env.bandwidth_90deg_Hz[1]:.1f} Hz (nominal {float(env.nominal.metrics.bandwidth_90deg_Hz):.1f})")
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
        plotting.plot_envelope(env, a.plot, overwrite=a.overwrite,
                               title=f"{params.name}: {output}/{channel} envelope over {', '.join(axes)}")
        print(f"wrote {a.plot}")
    return 0
