"""``jaxsv fit``: physical parameters of a valve from bench files."""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from jaxsv.cli.common import (
    EXIT_FAILED,
    Failed,
    InputError,
    add_conditions,
    add_params_and_faults,
    add_system_options,
    build_system,
    check_outputs,
    deprecated,
    finished,
    load_faulted,
    nonnegative_int,
    parse_value,
    positive_int,
    say,
)

from .inspect import pairs

KINDS = ("step", "sweep", "bode", "static")
EXIT_UNTRUSTWORTHY = 3  # converged, files written, but a bound, correlation, chi2 or geometry says the result is nonsense
OUT_FILES = ("fitted.toml", "report.txt", "report.json", "fit.png")

_EPILOG = """\
kinds:
  step    time histories (any command: steps, chirps, ramps): the model is simulated with the
          recorded command (current, voltage or reference column) and compared with every
          recognised output column (spool/ram position, flows, pressures)
  sweep   swept- or stepped-sine frequency responses with an amplitude column: compared with the
          nonlinear model's stepped-sine response at each sweep's amplitude (seed 001's test)
  bode    frequency responses compared with the model linearised at the operating point
  static  static curves: steady states of the model. Several files are fitted jointly, each its
          own curve: against the drive (current -> flow, load_pressure, leakage) or against
          pressure at a fixed current (load_pressure or valve_pressure_drop -> flow)
  quasi-static
          a slow current sweep in time order (time, current, flow or pressure columns; cycles
          as recorded): steady states through the spool friction's play, so the hysteresis
          loop is fitted (free spool.F_coulomb), read through a sensor lag (--sensor-lag)

static files, one set-up each (FILE@KEY=VALUE,KEY=VALUE; every key optional):
  curve=X:Y        the curve [the one curve 'jaxsv inspect' lists for the file; else --curve]
  ports=P          open, loaded or blocked [blocked for current -> load_pressure or leakage, else
                   open; or --ports]
  current=VALUE    the fixed current of a curve against pressure, e.g. current=25mA [the file's
                   current column where it is constant]
  tare=VALUE|fit   a sensor offset of the file's Y, given (tare=0.2L/min) or fitted (an offset
                   in the report, with its interval; not in fitted.toml)
  polarity=P       as-read, reversed, or auto (the sign of Y that fits better at the start, said
                   in the report) [as-read]
  range=LO:HI      use only the points whose X (as read) lies within LO..HI, with units, either end
                   may be empty: flow.csv@range=-24mA:24mA leaves out a clipped plateau
  exclude=LO:HI    leave out the points whose X lies within LO..HI: dp.csv@exclude=:300psi
  A valve pressure drop is P_s - P_r - |P_L|, the load pressure taking the current's sign.
  Options for all files: --curve, --ports, --tare QUANTITY=fit, --invert QUANTITY[=auto],
  --range and --exclude (on any column of each file: --exclude leakage=2L/min:).
  Geometry that must fit together (a port no wider than the spool circumference, orifices
  below the nozzle bore) is enforced while fitting; the report says when it binds.

examples:
  jaxsv example-data bench
  jaxsv fit bench/step.csv --free feedback_spring.Kf,torque_motor.M0,armature.Ka --out fit-step
  jaxsv fit bench/sweeps.csv --kind bode --free feedback_spring.Kf,spool.d_spool --out fit-bode
  jaxsv fit bench/flow.csv --kind static --free ports.w,torque_motor.M0 --noise flow=0.05L/min
  jaxsv fit flow.csv@tare=fit pressure.csv leakage.csv dp.csv@current=25mA --kind static \\
      --free ports.w,ports.c_r --invert flow=auto --out fit-joint
  jaxsv fit sweep.csv --kind quasi-static --free ports.w,spool.F_coulomb --sensor-lag flow=1s --noise flow=0.05L/min

writes into --out: fitted.toml (the parameter set with the fitted values and their intervals
as sources; reload it with --params), report.txt, report.json and fit.png (fitted vs measured).
Exit status 1 when the fit does not converge, 3 when it converged but its report names a
problem (a parameter on its bound or undetermined, an interval of zero width, chi2/dof that the
stated noise cannot explain, implausible geometry; with --strict also parameters correlated
above 0.99); the files are written in every case."""


def add_parser(sub) -> dict:
    f = sub.add_parser(
        "fit", help="fit physical parameters to bench data (step, swept sine, Bode, static curve)",
        description="Fit the free physical parameters of a valve model to test-bench files by Levenberg-Marquardt "
        "(or Gauss-Newton / optax), starting from --params. Reports estimates with standard errors, 95 %% intervals, "
        "correlations and which parameters the data cannot determine. Check how a file reads with 'jaxsv inspect' first.",
        formatter_class=argparse.RawDescriptionHelpFormatter, epilog=_EPILOG,
    )
    f.add_argument("data", nargs="+", metavar="FILE[@KEY=VALUE,...]",
                   help="bench file(s) of the same kind; all are fitted at once with shared parameters "
                        "(static: a set-up per file, see below)")
    f.add_argument("--free", required=True, metavar="NAME,NAME",
                   help="parameters to fit, comma separated (see 'jaxsv params'), e.g. feedback_spring.Kf,torque_motor.M0")
    f.add_argument("--kind", choices=(*KINDS, "quasi-static"), default="step", help="what the files hold [step]")
    add_params_and_faults(f)
    add_system_options(f)
    f.add_argument("--bound", action="append", default=[], metavar="NAME=LO:HI", help="bounds of a free parameter in SI (repeatable)")
    add_data_options(f)
    f.add_argument("--sensor-lag", default=None, metavar="QUANTITY[=START]",
                   help="quasi-static: the measured quantity (flow, pressure, leakage ...) is read through a first-order "
                        "sensor lag, fitted as a nuisance parameter from START [0.5s]: --sensor-lag flow=1s")
    f.add_argument("--method", choices=["lm", "tr", "gn", "adam", "lbfgs"], default="lm",
                   help="optimiser: Levenberg-Marquardt (lm), as a trust region (tr), Gauss-Newton (gn), adam, lbfgs [lm]")
    f.add_argument("--starts", type=nonnegative_int, default=0, metavar="N", help="extra random starts within the bounds, vmapped [0]")
    f.add_argument("--robust", choices=["cauchy", "huber"], default=None, help="robust loss against outliers [least squares]")
    f.add_argument("--max-iterations", type=positive_int, default=100, metavar="N", help="[100]")
    f.add_argument("--out", type=Path, default=Path("fit"), metavar="DIR", help=f"folder for {', '.join(OUT_FILES)} [fit]")
    f.add_argument("--overwrite", action="store_true", help="replace files already in --out")
    f.add_argument("--quiet", action="store_true", help="no progress lines (compiling, per iteration) on stderr")
    f.add_argument("--strict", action="store_true",
                   help="exit status 3 also for the report's warnings (parameters correlated above 0.99)")
    f.set_defaults(ports=None)  # static: each file's ports follow from its curve unless given
    return {"fit": run_fit}


def add_data_options(p) -> None:
    """The options saying how to read the files and which noise they carry (shared with
    ``jaxsv diagnose``)."""
    p.add_argument("--output-var", default=None, metavar="NAME",
                   help="sweep/bode: the model output the response is of (x_v, x_p, e_p, Q_L ...) [x_v open loop, x_p closed loop]")
    deprecated(p, "--output", "--output-var", "output_var")
    p.add_argument("--curve", default=None, metavar="X:Y",
                   help="static: the curve's quantities in every file without its own curve= [each file's one curve]")
    p.add_argument("--noise", action="append", default=[], metavar="QUANTITY=VALUE",
                   help="measurement noise (1 sigma) of a column, with its unit: spool_position=0.3um, flow=0.05L/min; "
                        "for sweep/bode magnitude=1%% (of the ratio) and phase=0.5deg. Without it the noise is estimated "
                        "and the intervals are scaled by the residual")
    p.add_argument("--unit", action="append", default=[], metavar="COLUMN=UNIT", help="override or supply a column's unit")
    p.add_argument("--column", action="append", default=[], metavar="QUANTITY=COLUMN", help="say which column holds a quantity")
    p.add_argument("--invert", action="append", default=[], metavar="QUANTITY[=auto]",
                   help="reverse the sign of a quantity's column (a bench wired with the other polarity), e.g. --invert flow; "
                        "static fits: --invert flow=auto chooses each file's sign by the better fit")
    p.add_argument("--range", action="append", default=[], metavar="QUANTITY=LO:HI",
                   help="use only the points whose QUANTITY lies within LO..HI, with units (either end may be left "
                        "empty): --range current=-20mA:20mA (a clipped plateau left out), --range frequency=:200Hz, "
                        "--range coherence=0.9:, --range time=0.1s:0.4s (a time history: the samples compared)")
    p.add_argument("--exclude", action="append", default=[], metavar="QUANTITY=LO:HI",
                   help="leave out the points whose QUANTITY lies within LO..HI (repeatable): --exclude current=24mA:26mA, "
                        "--exclude time=52ms:53ms (a glitch; the model is still driven through it)")
    p.add_argument("--tare", action="append", default=[], metavar="QUANTITY=VALUE|fit",
                   help="subtract a sensor offset from a quantity's column, with its unit: --tare flow=0.2L/min; "
                        "static fits: --tare flow=fit fits one offset per file")
    add_conditions(p)  # the bench's supply pressure and oil temperature, as in every command


_NOISE_EXAMPLE = {"m": "um", "m^3/s": "L/min", "Pa": "bar", "A": "mA", "V": "mV", "rad": "deg", "1": "%", "s": "ms",
                  "K": "K", "Hz": "Hz"}


def noise_unit(quantity: str) -> str:
    """The SI unit a --noise level of a bench quantity is in (magnitude: relative, "1")."""
    from ..readers import QUANTITIES

    return "1" if quantity == "magnitude" else QUANTITIES[quantity][0]


def check_noise(items) -> dict:
    """``["spool_position=0.3um"]`` -> ``{"spool_position": (3e-7, "m")}``, refusing an unknown
    quantity, a missing unit and a unit of another dimension, each named with the quantity's unit."""
    from ..readers import QUANTITIES

    out = {}
    for q, text in pairs(items, "noise").items():
        if q not in QUANTITIES:
            raise InputError(f"--noise {q}={text}: unknown quantity {q!r}; quantities are {', '.join(QUANTITIES)}")
        value, si = parse_value(text, f"--noise {q}")
        want = noise_unit(q)
        example = f"{q}={text.strip()}{_NOISE_EXAMPLE.get(want, want)}"
        if not si:
            raise InputError(f"--noise {q}={text}: give the unit ({q} is in {want}), e.g. {example}")
        if si != want:
            raise InputError(f"--noise {q}={text}: the unit measures {si}, but {q} is in {want}; "
                             f"e.g. {q}=0.3{_NOISE_EXAMPLE.get(want, want)}")
        if not value > 0:
            raise InputError(f"--noise {q}={text}: the noise level must be > 0")
        out[q] = (value, si)
    return out


def point_window(quantity: str, text: str, keep: bool, option: str):
    """``("current", "-20mA:20mA", True, ...)`` -> a :class:`identification.readers.PointWindow`
    in SI, refusing an unknown quantity, a missing or wrong unit and an empty window."""
    from ..readers import QUANTITIES, PointWindow

    if quantity not in QUANTITIES:
        raise InputError(f"{option}: unknown quantity {quantity!r}; quantities are {', '.join(QUANTITIES)}")
    want = QUANTITIES[quantity][0]
    lo_text, colon, hi_text = text.partition(":")
    if not colon or not (lo_text.strip() or hi_text.strip()):
        raise InputError(f"{option}: write LO:HI with units, either end may be empty, e.g. {quantity}=:{_example(want)}")
    ends = []
    for end, default in ((lo_text.strip(), -float("inf")), (hi_text.strip(), float("inf"))):
        if not end:
            ends.append(default)
            continue
        value, unit = parse_value(end, option)
        if unit != want and not (want == "1" and unit == ""):
            raise InputError(f"{option}: {end!r} is {'without unit' if not unit else f'in {unit}'}, but {quantity} is in "
                             f"{want}: e.g. {quantity}={_example(want)}:")
        ends.append(value)
    if not ends[0] < ends[1]:
        raise InputError(f"{option}: the window is empty (LO must be below HI)")
    return PointWindow(quantity, ends[0], ends[1], keep, option)


def _example(si: str) -> str:
    return "1" + _NOISE_EXAMPLE.get(si, si) if si != "1" else "0.9"


def point_windows(a) -> list:
    """The windows of ``--range`` and ``--exclude`` (:func:`point_window`)."""
    out = []
    for flag, keep in (("range", True), ("exclude", False)):
        for text in getattr(a, flag, []):
            q, eq, window = (w.strip() for w in text.partition("="))
            if not eq:
                raise InputError(f"--{flag} {text!r}: write QUANTITY=LO:HI, e.g. current=-20mA:20mA")
            out.append(point_window(q, window, keep, f"--{flag} {text}"))
    return out


def _bounds(a, free) -> dict:
    out = {}
    for name, text in pairs(a.bound, "bound").items():
        if name not in free:
            raise InputError(f"--bound {name}: not a free parameter ({', '.join(free)})")
        lo, colon, hi = text.partition(":")
        try:
            out[name] = (float(lo), float(hi))
        except ValueError:
            raise InputError(f"--bound {name}={text}: write NAME=LO:HI in SI, e.g. feedback_spring.Kf=1000:5000") from None
        if not colon or not out[name][0] < out[name][1]:
            raise InputError(f"--bound {name}={text}: need LO < HI")
    return out


def _nuisance_options(a) -> tuple[set, set]:
    """The quantities of ``--tare QUANTITY=fit`` and of ``--invert QUANTITY=auto`` (static fits)."""
    fitted = {q for q, v in pairs(getattr(a, "tare", []), "tare").items() if v == "fit"}
    auto = {t.partition("=")[0] for t in getattr(a, "invert", []) if t.partition("=")[2] == "auto"}
    return fitted, auto


def _adjustments(a, invert=(), tare=()):
    """``adjust(quantity, values)``: the columns with --invert and --tare applied (SI; the
    tare is subtracted from the value as read, before the sign is reversed); ``invert`` and
    ``tare`` (``QUANTITY=VALUE`` texts) add a file's own."""
    from ..readers import QUANTITIES

    fitted, auto = _nuisance_options(a)
    invert = {t for t in getattr(a, "invert", []) if t.partition("=")[0] not in auto} | set(invert)
    given = {q: v for q, v in pairs(getattr(a, "tare", []), "tare").items() if q not in fitted}
    tare = {q: parse_value(v, f"--tare {q}") for q, v in {**given, **pairs(list(tare), "tare")}.items()}
    for q in invert | set(tare) | fitted | auto:
        if q not in QUANTITIES:
            raise InputError(f"--invert/--tare {q!r}: not a quantity; quantities are {', '.join(QUANTITIES)}")
    for q, (_, unit) in tare.items():
        if unit and unit != QUANTITIES[q][0]:
            raise InputError(f"--tare {q}: the unit measures {unit}, not {q.replace('_', ' ')} ({QUANTITIES[q][0]})")

    def adjust(quantity, values):
        v = values - tare[quantity][0] if quantity in tare else values
        return -v if quantity in invert else v

    return adjust


def build_experiments(a, system, drive, const, params=None) -> tuple[list, bool]:
    """The experiments of the files, and whether every noise level was given (``params``: the
    parameter set fitted, for a static curve against the valve pressure drop)."""
    import jax.numpy as jnp
    import numpy as np

    from ..experiments import OUTPUT_OF, FrequencyDomain, TimeDomain
    from ..readers import read_frequency_response, read_time_history

    noise = check_noise(a.noise)
    if a.kind != "static" and any(_nuisance_options(a)):
        raise InputError(f"--tare QUANTITY=fit and --invert QUANTITY=auto are for --kind static, not {a.kind}")
    used = set()
    if getattr(a, "sensor_lag", None) and a.kind != "quasi-static":
        raise InputError(f"--sensor-lag: only with --kind quasi-static (not {a.kind})")
    kw = {"units": pairs(a.unit, "unit", last=True), "columns": pairs(a.column, "column")}
    select = point_windows(a)
    if select and a.kind == "quasi-static":
        raise InputError("--range/--exclude: a quasi-static sweep is fitted as recorded, every cycle through its sensor lag; "
                         "cut the file to the cycles wanted")
    adjust = _adjustments(a)
    experiments, known = [], True
    for path in a.data:
        if a.kind == "step":
            quantity_of = {v: k for k, v in OUTPUT_OF.items()}
            for h in read_time_history(path, select=select, **kw):
                _say_left_out(path, h, select)
                h.signals = {q: adjust(q, v) for q, v in h.signals.items()}
                e = TimeDomain.from_history(system, h, noise={q: v for q, (v, _) in noise.items()})
                known &= all(quantity_of[k] in noise for k in e.measured)
                used |= {quantity_of[k] for k in e.measured}
                experiments.append(e)
        elif a.kind in ("sweep", "bode"):
            output = a.output_var or ("x_p" if "x_p" in system.output_units and a.system == "closed-loop" else "x_v")
            if output not in system.output_units:
                raise InputError(f"--output-var {output!r}: the system's outputs are {', '.join(system.output_units)}")
            mag = noise.get("magnitude", (0.01, "1"))[0]
            ph = noise.get("phase", (np.deg2rad(0.5), "rad"))[0]
            known &= "magnitude" in noise and "phase" in noise
            used |= {"magnitude", "phase"}
            for d in read_frequency_response(path, select=select, **kw):
                _say_left_out(path, d, select)
                if a.kind == "sweep" and d.amplitude is None:
                    raise InputError(f"{path} [{d.label}]: --kind sweep needs an amplitude column (the input amplitude of "
                                     "each sweep); use --kind bode to compare with the linearised model")
                experiments.append(FrequencyDomain(
                    system, drive, output, jnp.asarray(d.freq_Hz), jnp.asarray(d.complex), jnp.asarray(mag), jnp.asarray(ph),
                    {drive: jnp.asarray(0.0), **{k: jnp.asarray(v) for k, v in const.items()}},
                    mode="sine" if a.kind == "sweep" else "linear", amplitude=d.amplitude, relative=d.relative,
                    name=f"{Path(path).name} [{d.label}]"))
        elif a.kind == "quasi-static":
            from ..sweeps import sweep_experiments

            lag, _, start = (a.sensor_lag or "").partition("=")
            tau, unit = parse_value(start, "--sensor-lag") if start else (0.5, "s")
            if unit not in ("s", "") or not tau > 0:
                raise InputError(f"--sensor-lag {a.sensor_lag}: the start is a time constant > 0, e.g. {lag}=1s")
            histories = read_time_history(path, **kw)
            for h in histories:
                h.signals = {q: adjust(q, v) for q, v in h.signals.items()}
            found = sweep_experiments(histories, system, drive, noise={q: v for q, (v, _) in noise.items()}, lag=lag or None, tau=tau,
                                      source=path)
            quantity_of = {v: k for k, v in OUTPUT_OF.items()}
            known &= all(quantity_of[e.output] in noise for e in found)
            used |= {quantity_of[e.output] for e in found}
            experiments += found
        else:
            for e, q in static_experiments(a, path, noise, kw, (system, drive, const) if a.ports else None, params, select):
                known &= q in noise
                used.add(q)
                experiments.append(e)
    unused = sorted(set(noise) - used)
    if unused:
        raise InputError(f"--noise {unused[0]}: no {unused[0]} in the data of --kind {a.kind} (measured: {', '.join(sorted(used)) or 'nothing'})")
    return experiments, known


def _say_left_out(path, run, select) -> None:
    if run.left_out:
        say(f"{Path(path).name} [{run.label}]: {run.left_out} point(s) left out ({', '.join(map(str, select))})")


_FILE_KEYS = ("curve", "ports", "current", "tare", "polarity", "range", "exclude")
_PRESSURE_AXES = ("load_pressure", "valve_pressure_drop")  # curves against pressure at a fixed current


def file_setup(text: str) -> tuple[str, dict]:
    """``"dp.csv@curve=valve_pressure_drop:flow,current=25mA"`` -> ``("dp.csv", {...})``: a
    static file and its own set-up (:data:`_FILE_KEYS`); a name that is itself a file, or has
    no ``@KEY=`` tail, is all path."""
    path, at, tail = text.rpartition("@")
    if not at or "=" not in tail or Path(text).exists():
        return text, {}
    out = {}
    for item in tail.split(","):
        k, eq, v = (w.strip() for w in item.partition("="))
        if not eq or k not in _FILE_KEYS or not v:
            raise InputError(f"{text}: write FILE@KEY=VALUE,KEY=VALUE with keys {', '.join(_FILE_KEYS)} "
                             f"(e.g. {path}@curve=current:load_pressure), not {item!r}")
        if k in out:
            raise InputError(f"{text}: {k}= is given twice")
        out[k] = v
    if out.get("ports", "open") not in ("open", "loaded", "blocked"):
        raise InputError(f"{text}: ports={out['ports']}: write open, loaded or blocked")
    if out.get("polarity", "auto") not in ("auto", "as-read", "reversed"):
        raise InputError(f"{text}: polarity={out['polarity']}: write as-read, reversed or auto")
    return path, out


def _constant(values, rtol: float = 0.05) -> bool:
    """Whether a column holds one setting (its spread within ``rtol`` of its largest value)."""
    import numpy as np

    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    return v.size > 0 and float(np.ptp(v)) <= rtol * float(np.max(np.abs(v)))


def _detect_curve(table, path, drive) -> tuple[str, str]:
    """The one static curve a file holds: the curves 'jaxsv inspect' lists, less those against
    a column that holds one setting (the fixed current of a curve against pressure)."""
    found = []
    for use, (ok, _) in table.uses().items():
        if ok and use.startswith("static curve "):
            x, _, y = use[len("static curve "):].partition(" -> ")
            col = table.by_quantity(x)
            if x in (drive, *_PRESSURE_AXES) and not _constant(col.values):
                found.append((x, y))
    if len(found) != 1:
        which = ", ".join(f"{x}:{y}" for x, y in found) or "none"
        raise InputError(f"{path}: {'no static curve' if not found else 'several static curves'} found ({which}); "
                         f"name it: {path}@curve=X:Y (see 'jaxsv inspect {path}')")
    return found[0]


def _fixed_drive(table, path, setup, drive, x, run) -> float:
    """The fixed current [SI] of a curve against pressure: ``current=`` of the file's set-up, else
    the run's own current column where it holds one setting."""
    import numpy as np

    from ..readers import read_static_curve

    if "current" in setup:
        value, unit = parse_value(setup["current"], f"{path}@current")
        if unit not in ("A", ""):
            raise InputError(f"{path}@current={setup['current']}: give a current, e.g. current=25mA")
        return value
    if table.by_quantity(drive) is not None:
        col = {c.label: c.y for c in read_static_curve(table, x=x, y=drive)}[run]
        if _constant(col):
            return float(np.median(col))
    raise InputError(f"{path}: a curve against {x.replace('_', ' ')} needs its fixed current: {path}@current=25mA "
                     "(or a current column holding one setting)")


def static_experiments(a, spec, noise, kw, given=None, params=None, select=()) -> list:
    """``[(StaticCurveExperiment, y quantity)]`` of one static file ``FILE[@KEY=VALUE,...]``
    (:func:`file_setup`), one per run: its curve, its ports (``given``: the ``(system, drive,
    constant inputs)`` of the command's --ports, unless the file names its own), its fixed
    current, tare, polarity and the points used (``select``, the command's windows, and the
    file's own ``range=``/``exclude=`` on the curve's x)."""
    import jax.numpy as jnp
    import numpy as np

    from jaxsv import load_params
    from jaxsv.family import get_family

    from ..experiments import OUTPUT_OF, StaticCurveExperiment
    from ..readers import read_static_curve, read_table

    path, setup = file_setup(str(spec))
    fit_only = [k for k in ("tare", "polarity") if setup.get(k) in ("fit", "auto")] + sorted(set().union(*_nuisance_options(a)))
    if fit_only and getattr(a, "command", "fit") != "fit":
        raise InputError(f"{spec}: fitted tares and polarities are for 'jaxsv fit'")
    table = read_table(path, **kw)
    drive = "voltage" if getattr(a, "drive", "current") == "voltage" else "current"
    curve = setup.get("curve") or a.curve
    if curve:
        x, colon, y = curve.partition(":")
        if not colon:
            raise InputError(f"--curve {curve!r}: write X:Y, e.g. current:flow")
    else:
        x, y = _detect_curve(table, path, drive)
    ports = setup.get("ports") or a.ports or ("blocked" if x == drive and y in ("load_pressure", "leakage") else "open")
    if given is None or "ports" in setup:
        system, drive, _, const = build_system(argparse.Namespace(**{**vars(a), "ports": ports}), params)
    else:
        system, drive, const = given
    where = f"{path}: curve {x}:{y}"
    if x != drive and x not in _PRESSURE_AXES:
        raise InputError(f"{where}: the curve's x must be the drive ({drive}; set --drive) or a pressure "
                         f"({', '.join(_PRESSURE_AXES)}) at a fixed current")
    if x in _PRESSURE_AXES and "load_pressure" not in system.input_names:
        raise InputError(f"{where}: a curve against pressure needs the ports open to a load (ports=open or loaded), not {ports}")
    if y not in OUTPUT_OF or OUTPUT_OF[y] not in system.output_units:
        raise InputError(f"{where}: the system has no output for {y!r}")
    fitted, auto = _nuisance_options(a)
    tare_text = setup.get("tare")
    fit_tare = tare_text == "fit" or (tare_text is None and y in fitted)
    polarity = setup.get("polarity", "auto" if y in auto else "as-read")
    adjust = _adjustments(a, invert=[y] if polarity == "reversed" else [],
                          tare=[f"{y}={tare_text}"] if tare_text not in (None, "fit") else [])
    params = params if params is not None else load_params(a.params)
    out = []
    name = Path(path).name
    select = [*select, *(point_window(x, setup[k], k == "range", f"{path}@{k}={setup[k]}")
                         for k in ("range", "exclude") if k in setup)]
    for c in read_static_curve(table, x=x, y=y, select=select, **kw):
        _say_left_out(path, c, select)
        xs, ys = adjust(x, c.x), adjust(y, c.y)
        inputs, sweep = dict(const), drive
        if x in _PRESSURE_AXES:
            fixed = _fixed_drive(table, path, setup, drive, x, c.label)
            if x == "valve_pressure_drop":  # Merritt sec. 5.2: P_v = P_s - P_r - |P_L|, P_L of the current's sign
                Ps, Pr = get_family(params).supply_pressures(params)
                xs = np.sign(fixed) * (float(Ps) - float(Pr) - xs)
            inputs, sweep = {**{k: v for k, v in const.items() if k != "load_pressure"}, drive: fixed}, "load_pressure"
        sigma = noise[y][0] if y in noise else c.noise_estimate()
        out.append((StaticCurveExperiment(system, drive, OUTPUT_OF[y], jnp.asarray(xs), jnp.asarray(ys), jnp.asarray(sigma),
                                          name=f"{name} [{c.label}]", sweep=sweep, inputs=inputs,
                                          tare=f"tare of {y} in {name}" if fit_tare else None,
                                          polarity=f"{y} in {name}" if polarity == "auto" else None), y))
    return out


def bench_error(e) -> InputError:
    """A bench-file error as a command-line message (the option spellings only)."""
    return InputError(re.sub(r" \(columns=\{[^)]*\}\)", "", str(e)))


def _command(a) -> str:
    """The command line of this run, every option spelt out (defaults included)."""
    import shlex

    words = ["jaxsv", "fit", *map(str, a.data)]
    for key, value in vars(a).items():
        if key in ("data", "command") or callable(value) or value is None or value is False or value == []:
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            words.append(flag)
        else:
            for v in value if isinstance(value, list) else [value]:
                words += [flag, str(v)]
    return " ".join(shlex.quote(w) for w in words)


def run_fit(a) -> int:
    from jaxsv import parameters
    from jaxsv.io import check_writable

    from ..fit import FitError, fit
    from ..plots import plot_fit
    from ..readers import BenchDataError

    free = [n.strip() for n in a.free.split(",") if n.strip()]
    if not free:
        raise InputError("--free: name at least one parameter")
    check_noise(a.noise)
    check_outputs(folders={"--out": (a.out, OUT_FILES)}, overwrite=a.overwrite)  # before any work and any file
    params = load_faulted(a)
    for name in free:
        parameters.get(params, name)  # an unknown name is refused before the data are read
    bounds = _bounds(a, free)
    system, drive, _, const = build_system(a)
    if a.kind == "step" and const:
        raise InputError("--kind step with --ports loaded is not supported: the load pressure must be a recorded column")
    try:
        experiments, known = build_experiments(a, system, drive, const, params)
    except BenchDataError as e:
        raise bench_error(e) from None
    if a.robust and any(getattr(e, "polarity", None) for e in experiments):
        raise InputError("a polarity chosen by the fit (polarity=auto, --invert QUANTITY=auto) needs least squares: drop --robust")
    if a.kind == "quasi-static":
        from ..sweeps import prepare_fit

        params, free, bounds = prepare_fit(params, free, bounds, experiments)
    n_points = sum(e.size for e in experiments)
    say(f"fitting {', '.join(free)} to {len(experiments)} experiment(s), {n_points} residuals ({a.kind}); compiling the "
        "model and its derivatives takes 20-60 s before the first iteration")
    try:
        res = fit(params, experiments, free, bounds=bounds, method=a.method, starts=a.starts, robust=a.robust,
                  max_iterations=a.max_iterations, noise_known=known and a.robust is None, progress=not a.quiet)
    except FitError as e:
        raise Failed(str(e)) from None
    if a.kind == "quasi-static":
        from ..sweeps import finish_fit

        res, experiments, params = finish_fit(res, experiments)
    from jaxsv.params import read_param_file

    a.out.mkdir(parents=True, exist_ok=True)
    paths = [check_writable(a.out / n, a.overwrite) for n in OUT_FILES]
    sources = ", ".join(a.data)
    command = _command(a)
    res.save(paths[0], description=f"fitted to {sources} by: {command}", overwrite=a.overwrite,
             sources=read_param_file(a.params).sources)
    report = res.report()
    paths[1].write_text(f"{command}\n\n{report}\n")
    res.save_json(paths[2], overwrite=a.overwrite)
    plot_fit(res.params, list(res.experiments), paths[3], overwrite=a.overwrite, start=params,
             residuals=(res.residuals, res.start_residuals) if a.robust is None else ({}, {}),  # robust: transformed
             title=f"jaxsv fit ({res.method}): chi2/dof = {res.chi2 / max(res.dof, 1):.3g}")
    print(report)
    print(f"wrote {', '.join(str(p) for p in paths)}")
    if not res.converged:
        finished()  # the report of a fit that did not converge stays
        print(f"jaxsv: error: the fit did not converge ({res.message}); see {paths[1]}", file=sys.stderr)
        return EXIT_FAILED
    named = res.flags + (res.warnings if a.strict else [])
    if named:
        finished()  # its files stay: they say what is wrong
        print(f"jaxsv: warning: the fit stopped, but is not trustworthy ({len(named)} problem(s)):", file=sys.stderr)
        for f in named:
            print(f"  {f}", file=sys.stderr)
        return EXIT_UNTRUSTWORTHY
    return 0
