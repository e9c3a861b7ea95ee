"""Shared fixtures. JAX runs in 64-bit mode for every test (jaxsv requires it).

One persistent compilation cache serves the whole run: a folder made for it in the temporary
directory, shared by the pytest-xdist workers (they inherit its name from the controller) and
by the command-line calls, in process and in subprocesses (``JAXSV_COMPILATION_CACHE`` names
it), and removed when the run ends. A program compiled by one test file loads in a later one
instead of compiling again (in another worker, or after this worker freed its programs, see
below); the user's own cache (``~/.cache/jaxsv``) is never touched.
tests/test_compile_cache.py tests the command line's cache on folders of its own.

Two tiers beyond the fast one (``-m 'not slow'``): the default run, and ``--extended``, which adds
the tests marked ``extended`` -- heavy variants of a check that a cheaper default test already
makes (another parameter value, another family whose own files test the same thing, a repeated
statistical draw). The default run is meant to stay inside 15 minutes on 2 cores (README, "Two
commands", says what it takes); run ``--extended`` before a release or after touching what such
a test guards."""

import gc
import os
import shutil
import tempfile

_CACHE_OWNER = "JAXSV_TEST_CACHE_OWNER"  # the process that made the run's cache folder (and removes it)
if not os.environ.get(_CACHE_OWNER):
    os.environ[_CACHE_OWNER] = str(os.getpid())
    os.environ["JAXSV_COMPILATION_CACHE"] = tempfile.mkdtemp(prefix="jaxsv-test-compilation-cache-")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import pytest  # noqa: E402

import jaxsv  # noqa: E402
from jaxsv import compile_cache  # noqa: E402

compile_cache.enable()  # the run's folder, as every command-line call of the run will use it


def _memory_mappings() -> tuple[int, int] | None:
    """``(mappings held by this process, the kernel's vm.max_map_count)``, or ``None`` where
    ``/proc`` does not say (not Linux)."""
    try:
        with open("/proc/self/maps") as maps, open("/proc/sys/vm/max_map_count") as limit:
            return sum(1 for _ in maps), int(limit.read())
    except (OSError, ValueError):
        return None


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Free the compiled programs when a test file ends and this worker holds more than half
    of the kernel's memory-mapping limit (every file's end where ``/proc`` does not say).
    Every XLA:CPU executable holds a few memory mappings of JIT code, and a worker that kept
    the whole suite's (56,600 mappings seen near the end of a default run) reaches the
    kernel's ``vm.max_map_count`` of 65,530: LLVM's next code allocation fails and the
    worker dies in ``backend_compile_and_load`` with a segmentation fault.
    ``jax.clear_caches`` drops them (300 small programs: 970 mappings, all returned). Below
    that, a later file reuses what an earlier one traced and compiled in this worker."""
    yield
    held = _memory_mappings()
    if held is None or 2 * held[0] > held[1]:
        jax.clear_caches()
        gc.collect()


@pytest.fixture(scope="session")
def moog31():
    return jaxsv.load_params("moog31")


@pytest.fixture(scope="session")
def open_loop():
    """Voltage-driven valve on open ports (seed 000 Figs. 2, 5, 7)."""
    return jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="voltage"))


@pytest.fixture(scope="session")
def closed_loop():
    """The 12-state servo actuator of seed 000."""
    return jaxsv.ClosedLoop(jaxsv.TwoStageValve())


@pytest.fixture(scope="session")
def step_times():
    return jnp.linspace(0.0, 0.02, 201)


def pytest_unconfigure(config):
    if os.environ.get(_CACHE_OWNER) == str(os.getpid()):
        shutil.rmtree(os.environ["JAXSV_COMPILATION_CACHE"], ignore_errors=True)


def pytest_addoption(parser):
    parser.addoption("--extended", action="store_true", default=False,
                     help="also run the tests marked 'extended' (heavy variants; the whole suite, ~20 min on 2 cores)")


HEAVY_FIRST = (
    "test_family_conformance.py", "test_transforms.py", "test_diagnosis.py", "test_analysis.py", "test_cli_fit.py",
    "test_fit_quasi_static.py", "test_fit_joint.py", "test_fit.py", "test_fit_static.py", "test_diagnosis_model_error.py",
    "test_diagnosis_blocked_ports.py", "test_drehsv_static.py", "test_ddv_dynamics.py", "test_swept_sine.py",
    "test_envelope.py", "test_ddv_diagnose.py", "test_fault_models.py",
)
"""The longest test files of a default run, longest first (seconds summed per file on 2 cores:
195, 129, 115, 110, 97, 93, 90, 82, 82, 80, 78, 74, 68, 67, 55, 53, 50 s); they run first,
every other file after them in collection order. A stale list only schedules worse."""


def pytest_configure(config):
    """pytest-xdist hands out test files by their number of tests, most first
    (``--loadscope-reorder``), which left the few-test, compile-heavy files for last, one worker
    running alone: here they are handed out in the order of :func:`pytest_collection_modifyitems`,
    the longest first (the longest-processing-time rule)."""
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    """Deselect the ``extended`` tier unless ``--extended`` is given. A test module may also put
    parametrised cases in that tier with a function ``extended_tier(item) -> bool``. The files of
    :data:`HEAVY_FIRST` come first, in its order (stable: tests keep their order in a file)."""
    rank = {name: k for k, name in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
    for item in items:
        rule = getattr(getattr(item, "module", None), "extended_tier", None)
        if rule is not None and rule(item):
            item.add_marker(pytest.mark.extended)
    if config.getoption("--extended"):
        return
    kept = [item for item in items if item.get_closest_marker("extended") is None]
    if len(kept) < len(items):
        config.hook.pytest_deselected(items=[item for item in items if item not in kept])
        items[:] = kept

