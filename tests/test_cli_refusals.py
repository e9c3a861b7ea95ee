"""Bad command lines refused up front, through the installed ``jaxsv`` console script: every case
exits before any model is compiled, with one ``jaxsv: error:`` line naming the mistake, status 2,
and the folder exactly as it was. The processes run a few at a time (each costs a JAX import)."""

import gc
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import pytest

JAXSV = shutil.which("jaxsv")
pytestmark = pytest.mark.skipif(JAXSV is None, reason="the jaxsv console script is not installed")

STEP_CSV = "time (s),current (mA),spool position (um),flow (L/min)\n" + "\n".join(
    f"{k * 1e-4:g},{4.0 * (k > 10):g},{0.1 * k:g},{0.01 * k:g}" for k in range(60))
FIT = ["fit", "run.csv", "--free", "feedback_spring.Kf"]

# (command line, exit status, text the one error line must hold)
CASES = [
    # silent wrong answers: --noise must name a measured quantity and carry a unit of its dimension
    (FIT + ["--noise", "spool_position=0.3kg"], 2, "the unit measures kg, but spool_position is in m"),
    (FIT + ["--noise", "foo=1um"], 2, "unknown quantity 'foo'"),
    (FIT + ["--noise", "spool_position=0.3"], 2, "give the unit (spool_position is in m), e.g. spool_position=0.3um"),
    (FIT + ["--noise", "ram_position=1um"], 2, "no ram_position in the data of --kind step"),
    (FIT + ["--noise", "flow=-1L/min"], 2, "must be > 0"),
    (["diagnose", "run.csv", "--noise", "flow=2"], 2, "give the unit (flow is in m^3/s)"),
    # invalid numbers at parse time
    (["simulate", "--rtol", "-1", "--output", "s.csv"], 2, "argument --rtol: must be between 0 and 1"),
    (["simulate", "--samples", "1", "--output", "s.csv"], 2, "argument --samples: must be >= 2"),
    (["simulate", "--max-steps", "0", "--output", "s.csv"], 2, "argument --max-steps: must be >= 1"),
    (["simulate", "--duration-ms", "nan", "--output", "s.csv"], 2, "argument --duration-ms: must be > 0"),
    (FIT + ["--max-iterations", "0"], 2, "argument --max-iterations: must be >= 1"),
    (FIT + ["--starts", "-1"], 2, "argument --starts: must be >= 0"),
    (["envelope", "--chunk", "0", "--temperature-C", "0:50:2", "--output", "e.csv"], 2, "argument --chunk: must be >= 1"),
    (["bode", "--points", "x", "--output", "b.csv"], 2, "argument --points: 'x' is not an integer"),
    (["datasheet", "--supply-pressure-MPa", "-5"], 2, "argument --supply-pressure-MPa: must be > 0"),
    (["datasheet", "--supply-pressure-MPa", "20", "--supply-pressure-psi", "3000"], 2, "not allowed with argument"),
    (["static", "--curve", "flow", "--points", "2", "--output", "f.csv"], 2, "argument --points: must be >= 3"),
    # formats and path clashes before any work
    (["simulate", "--output", "s.csv", "--plot", "s.xyz"], 2, "--plot s.xyz: write a .png, .pdf or .svg file name"),
    (["simulate", "--output", "s.txt"], 2, "--output s.txt: write a .csv file name"),
    (["envelope", "--temperature-C", "0:50:2", "--output", "e.csv", "--points-output", "e.csv"], 2,
     "--points-output and --output name the same file e.csv"),
    (["simulate", "--output", "folder.csv", "--overwrite"], 2, "--output folder.csv is a folder; give a file name inside it"),
    (["simulate", "--output", "nowhere/s.csv"], 2, "folder nowhere does not exist"),
    (["simulate", "--output", "precious.csv"], 2, "precious.csv exists; refusing to overwrite it"),
    (FIT + ["--out", "run.csv"], 2, "--out run.csv is a file, not a folder"),
    (FIT + ["--out", "run.csv/fit"], 2, "--out run.csv/fit: run.csv is a file, not a folder"),
    (["example-data", "run.csv"], 2, "run.csv is a file, not a folder"),
    # wrong names, wrong drive, old spellings and negative ranges
    (FIT[:3] + ["feedback_spring.Kff"], 2, "unknown parameter 'feedback_spring.Kff'"),
    (FIT + ["--kind", "sweep"], 2, "no frequency column"),
    (["simulate", "--input", "step:amplitude_V=1", "--output", "s.csv"], 2, "add --drive voltage"),
    (["simulate", "--drive", "voltage", "--input", "step:amplitude_mA=5", "--output", "s.csv"], 2, "add --drive current"),
    (["envelope", "--temperature-C", "-10:50:3", "--output-var", "nope", "--output", "e.csv"], 2, "--output-var 'nope'"),
    (["envelope", "--supply-psi", "500:3000:2", "--output-var", "nope", "--output", "e.csv"], 2, "--output-var 'nope'"),
    (["simulate", "--no-such-option", "--output", "s.csv"], 2, "unrecognized arguments: --no-such-option"),
    (["--version"], 0, "jaxsv 0."),
]


def _snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.is_dir(), p.read_bytes() if p.is_file() else None) for p in folder.rglob("*")}


def _prepare(folder: Path) -> None:
    (folder / "run.csv").write_text(STEP_CSV)
    (folder / "precious.csv").write_text("precious")
    (folder / "folder.csv").mkdir()


def _run(args, cwd):
    return subprocess.run([JAXSV, *args], cwd=cwd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "JAX_PLATFORMS": "cpu"})


def _check(args, status, text, rc, out, err, folder, before):
    """'' if the outcome is right, else what went wrong."""
    err = err.strip()
    errors = [line for line in err.splitlines() if line.startswith("jaxsv: error:")]
    ok = rc == status and _snapshot(folder) == before and "Traceback" not in err
    if status:
        ok &= len(errors) == 1 and text in errors[0] and "={'" not in errors[0]  # no Python-API fragment
        ok &= "fitting" not in err and "compiling" not in err  # refused before any work
        ok &= all(line.startswith("jaxsv: ") for line in err.splitlines())  # nothing but jaxsv's own lines
    else:
        ok &= text in out
    return "" if ok else f"{' '.join(args)} -> {rc}: {err or out}"


@pytest.mark.parametrize("args, status, text", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_refusal(tmp_path, monkeypatch, capsys, args, status, text):
    """Each case through :func:`jaxsv.cli.main` (the console script's function, in this process)."""
    from jaxsv import cli

    _prepare(tmp_path)
    before = _snapshot(tmp_path)
    monkeypatch.chdir(tmp_path)
    try:
        rc = cli.main(list(args))
    except SystemExit as e:  # argparse: parse-time refusals and --version
        rc = e.code
    out, err = capsys.readouterr()
    assert not _check(args, status, text, rc, out, err, tmp_path, before)
    if "--supply-psi" in args:  # an old spelling still works, with a note
        assert "jaxsv: note: --supply-psi is now --supply-pressure-psi" in err


SUBPROCESS = [0, 6, 17, 28, len(CASES) - 1]
"""A case of each kind again through the installed console script, in separate processes: a
--noise unit, a parse-time number, a file format, the drive hint, --version."""


def test_refusals_through_the_console_script(tmp_path):
    folders = []
    for k in SUBPROCESS:
        folder = tmp_path / f"case{k}"
        folder.mkdir()
        _prepare(folder)
        folders.append((folder, _snapshot(folder)))
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(lambda k, f: _run(CASES[k][0], f[0]), SUBPROCESS, folders))
    failures = [_check(*CASES[k], r.returncode, r.stdout, r.stderr, *f) for k, f, r in zip(SUBPROCESS, folders, done)]
    assert not any(failures), "\n".join(failures)


def test_ctrl_c_stops_cleanly_and_removes_the_incomplete_output(tmp_path):
    """SIGINT while the fit compiles: exit 130, one line, and no half-made --out folder."""
    _prepare(tmp_path)
    before = _snapshot(tmp_path)
    proc = subprocess.Popen([JAXSV, *FIT, "--noise", "spool_position=0.3um", "--out", "fit/new"], cwd=tmp_path,
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env={**os.environ, "JAX_PLATFORMS": "cpu"})
    line = proc.stderr.readline()  # "jaxsv: fitting ..." is printed once the data are read, before compiling
    assert "fitting feedback_spring.Kf" in line, line
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1].startswith("jaxsv: interrupted") and "Traceback" not in err
    assert _snapshot(tmp_path) == before  # neither fit/ nor fit/new is left behind


def test_ctrl_c_raised_inside_a_garbage_collector_callback_is_delivered_again(capsys, monkeypatch):
    """Python drops an exception raised in a gc callback (JAX registers one): a Ctrl-C that
    lands there must still stop the command, by its delivery again a second later, and the
    dropped one is not reported ("Exception ignored in ...", with a traceback)."""
    from jaxsv.cli import _interruptible, _run
    from jaxsv.cli.common import EXIT_INTERRUPTED

    def slow_callback(phase, info):
        if phase == "start":
            time.sleep(0.5)  # the SIGINT arrives here; its KeyboardInterrupt is dropped

    def command(a):
        gc.callbacks.append(slow_callback)
        try:
            threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT)).start()
            gc.collect()
        finally:
            gc.callbacks.remove(slow_callback)
        end = time.monotonic() + 10.0
        while time.monotonic() < end:  # the work goes on: only a second delivery stops it
            time.sleep(0.01)
        return 0

    reported = []
    monkeypatch.setattr(sys, "unraisablehook", reported.append)
    start = time.monotonic()
    with _interruptible() as handled:
        status = _run(command, SimpleNamespace(), (), (), handled)
    assert status == EXIT_INTERRUPTED and time.monotonic() - start < 5.0
    assert capsys.readouterr().err.strip().splitlines()[-1] == "jaxsv: interrupted"
    assert reported == [] and sys.unraisablehook == reported.append  # not reported; the hook restored
