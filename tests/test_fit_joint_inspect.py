"""A fast `jaxsv inspect` (issue 15: 6-12 s a file, all of it importing JAX for nothing): the
command starts without JAX and prints what it printed before; and the lazy packages that allow
it keep their names (``jaxsv.simulate`` and ``identification.fit`` are the functions)."""

import importlib
import subprocess
import sys

from jaxsv import cli

FILE = "Current (mA)\tValve pressure drop (psi)\tFlow (L/min)\n8\t500\t14.1\n8\t1000\t13.0\n8\t2000\t10.5\n8\t2500\t9.0\n8\t3000\t7.6\n"

CHILD = """
import sys, time
t0 = time.perf_counter()
from jaxsv import cli
status = cli.main(["inspect", sys.argv[1]])
jax = sorted(m for m in sys.modules if m == "jax" or m.startswith("jax."))
print(f"status {status}, jax modules {len(jax)}, {time.perf_counter() - t0:.2f} s", file=sys.stderr)
"""


def test_inspect_runs_without_importing_jax_and_prints_the_same(tmp_path, capsys):
    f = tmp_path / "dp.txt"
    f.write_text(FILE)
    run = subprocess.run([sys.executable, "-c", CHILD, str(f)], capture_output=True, text=True, timeout=120)
    assert "status 0, jax modules 0," in run.stderr, run.stderr
    assert cli.main(["inspect", str(f)]) == 0  # in this process, JAX loaded: the same text
    assert run.stdout == capsys.readouterr().out
    assert "valve_pressure_drop psi" in run.stdout and "static curve valve_pressure_drop -> flow (1 run: 1 (5 points))" in run.stdout


def test_the_lazy_packages_keep_their_names():
    import identification
    import identification.fit as submodule  # noqa: F401  (binds the submodule: the name stays the function)
    import jaxsv
    import jaxsv.simulate  # noqa: F401
    from identification import fit

    assert callable(fit) and fit.__module__ == "identification.fit" and identification.fit is fit
    assert callable(jaxsv.simulate) and jaxsv.simulate.__name__ == "simulate"
    assert sys.modules["jaxsv.simulate"].SolverSettings is jaxsv.SolverSettings
    assert {"load_params", "simulate", "valves"} <= set(dir(jaxsv))


ANALYSIS_CHILD = """
import sys
from jaxsv.analysis import OperatingPointError
print(sorted(m for m in sys.modules if m.startswith("jaxsv.analysis.")))
"""


def test_the_analysis_package_loads_a_module_when_one_of_its_names_is_used():
    """The command line's error types need ``OperatingPointError``: its module alone is imported
    (not every analysis and matplotlib, 1 s), and every name of ``jaxsv.analysis`` still resolves
    to the object of its module."""
    import jaxsv.analysis as analysis

    run = subprocess.run([sys.executable, "-c", ANALYSIS_CHILD], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "['jaxsv.analysis.operating_point']"
    for name in analysis.__all__:
        value = getattr(analysis, name)
        assert getattr(importlib.import_module(value.__module__), name) is value and value.__name__ == name
    assert callable(analysis.datasheet) and analysis.static.__name__ == "jaxsv.analysis.static"
