"""The command line's persistent compilation cache: a second process compiles nothing.

Counted, not timed: JAX's monitoring events say how many executables a process asked the cache
for, how many it found there and how many it wrote. Every one counts, the diffrax solve
included: jaxsv traces its solves without diffrax's host-callback checks of the save times,
which JAX would not persist (jaxsv._solve._WithoutSaveTimeChecks)."""

import os
import subprocess
import sys

import pytest

from jaxsv import compile_cache

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

# runs a short CLI simulation in a fresh process and prints the cache's counters
_PROBE = """
import collections, logging, sys
import jax, jax.monitoring
counts = collections.Counter()
jax.monitoring.register_event_listener(lambda name, **kw: counts.update([name]))
jax.config.update("jax_log_compiles", True)  # its log names every function traced; "flat" is an export's
class Exports(logging.Handler):
    def emit(self, record):
        counts.update(["exported"] if record.getMessage().startswith("Finished tracing flat ") else [])
logging.getLogger("jax").addHandler(Exports())
logging.getLogger("jax").propagate = False
from jaxsv.cli import main
status = main(sys.argv[1:])
print("COUNTS", *(counts[f"/jax/compilation_cache/{k}"] for k in ("compile_requests_use_cache", "cache_hits", "cache_misses")),
      counts["exported"])
sys.exit(status)
"""


def _run(tmp_path, env_value, out_name):
    env = {**os.environ, compile_cache.ENV: env_value}
    args = ["simulate", "--params", "moog31", "--drive", "voltage", "--input", "step:amplitude_V=2.5", "--duration-ms", "2",
            "--output", str(tmp_path / out_name)]
    r = subprocess.run([sys.executable, "-c", _PROBE, *args], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("COUNTS"))
    return tuple(int(v) for v in line.split()[1:])  # requests, hits, written, programs exported


def test_second_process_loads_what_the_first_compiled(tmp_path):
    cache = tmp_path / "cache"
    requests1, hits1, written1, exported1 = _run(tmp_path, str(cache), "a.csv")
    assert requests1 > 0 and hits1 == 0 and written1 > 0  # a cold cache: everything compiled, the cacheable written
    assert len(list(cache.iterdir())) >= written1
    assert written1 == requests1  # every executable written, the time-domain solve included
    assert exported1 >= 1 and len(list((cache / "programs").iterdir())) == exported1  # the solve, traced and stored
    requests2, hits2, written2, exported2 = _run(tmp_path, str(cache), "b.csv")
    assert 0 < requests2 <= requests1  # fewer: the eager operations of the first one's tracing are not run again
    assert hits2 == requests2 and written2 == 0  # a second process loads every executable and compiles none
    assert exported2 == 0  # and traces none of the stored programs (jaxsv.program_cache)


def test_cache_is_off_on_request_and_in_the_default_place(monkeypatch, tmp_path):
    monkeypatch.setenv(compile_cache.ENV, "off")
    assert compile_cache.cache_dir() is None and compile_cache.enable() is None
    monkeypatch.delenv(compile_cache.ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compile_cache.cache_dir().parent == tmp_path / "jaxsv"


def test_an_unusable_cache_folder_is_a_note_not_a_failure(monkeypatch, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv(compile_cache.ENV, str(blocker / "cache"))
    assert compile_cache.enable() is None
    assert "no compilation cache" in capsys.readouterr().err
