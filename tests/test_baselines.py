"""The numba baselines of the benchmarks against jaxsv (tests/numba_checks.py), run by pytest in
a process of their own, so that numba's LLVM and its parallel threading layer never share a
process with the suite's XLA compilations. In three full runs (one on CI) a pytest worker died of
a segmentation fault inside an XLA compilation (``backend_compile_and_load``; the core showed the
dynamic linker's library list overwritten), each time in a worker that had run these checks
in-process earlier; shorter runs did not reproduce it, so the cause is not pinned down."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("numba", reason="numba is installed with the test extra")

pytestmark = pytest.mark.slow  # numba compiles its ports afresh in the child process (~50 s): outside the fast tier

HERE = Path(__file__).parent


def test_compiled_baselines_in_their_own_process():
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}  # not an xdist worker's settings
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(HERE / "numba_checks.py")],
                       cwd=HERE.parent, env=env, capture_output=True, text=True, timeout=900)
    out = r.stdout[-8000:] + r.stderr[-4000:]
    assert r.returncode == 0, out
    assert re.search(r"\b6 passed\b", r.stdout), out
