"""Which DREHSV coil is cut (seed 002 sec. 4.4; issue 12 "Show"): ``diagnose`` on a simulated
closed-loop step record with coil 3 disconnected ranks that coil's cut first and says which coils
the record cannot tell apart. The four coils drive one spool alike; the pilot flows tell the
hydraulic system, so the cut coil ties (equal chi2) with the other coil of its system and no
other. A short version of ``experiments/seed002_diagnose_coil.py`` (20 ms, 41 samples; the four
discrete coil cuts and one continuous fault, a clogged nozzle of system 1, as candidates)."""

import jax.numpy as jnp
import numpy as np
import pytest

from identification.diagnosis import diagnose
from identification.experiments import TimeDomain
from jaxsv import apply_fault, load_params, simulate
from jaxsv.signals import Step
from jaxsv.valves.drehsv import CHANNEL_SYSTEM
from jaxsv.valves.drehsv_family import closed_loop

pytestmark = pytest.mark.slow  # compile-heavy: outside the fast tier (-m 'not slow')

CUT = 3  # coil 3, hydraulic system 1
NOISE = {"x_v": 1e-6, "Q_pilot_1": 1e-3 / 60 * 0.003, "Q_pilot_2": 1e-3 / 60 * 0.003}  # 1 um, 0.3 % of 1 L/min
COILS = [f"coil_cut_{k}" for k in range(1, len(CHANNEL_SYSTEM) + 1)]


def test_the_cut_coil_ranks_first_tied_only_with_the_other_coil_of_its_system():
    p = load_params("drehsv")
    system = closed_loop()
    step = {"current": Step(0.2e-3 / float(p.loop.command_gain), start=2e-3)}  # a 0.2 mm spool step command
    ts = jnp.linspace(0.0, 0.02, 41)
    rec = simulate(system, apply_fault(p, f"coil_cut_{CUT}", 1.0), step, ts)
    exp = TimeDomain(system, step, ts, {k: rec[k] for k in NOISE}, dict(NOISE), start="rest", name="step, coil 3 cut")
    d = diagnose(system, p, [exp], faults=COILS + ["nozzle_clog_left_1"], separate=False)

    chi2 = {h.name: h.chi2 for h in d.hypotheses}
    same_system = {f"coil_cut_{k + 1}" for k, s in enumerate(CHANNEL_SYSTEM) if s == CHANNEL_SYSTEM[CUT - 1]}
    assert same_system == {"coil_cut_1", "coil_cut_3"}
    # ranked first: the cut coil's hypothesis explains the noise-free record (chi2 ~ 0), tied with
    # its system's other coil to round-off, the best of all
    assert d.best.name in same_system, d.report()
    np.testing.assert_allclose(chi2[f"coil_cut_{CUT}"], d.best.chi2, rtol=1e-6, atol=1e-9)
    assert d.best.chi2 < 1e-3, d.report()
    # ... and nothing else comes near: the other system's coils, the clogged nozzle, no fault
    for name in set(chi2) - same_system:
        assert chi2[name] > 10.0, d.report()
    # the diagnosis says which coils it cannot tell apart: the ambiguity group is exactly those two
    assert {h.name for h in d.group} == same_system, d.report()
    assert "one of 2 that this test does not tell apart" in d.conclusion(), d.report()
    e = d.get(f"coil_cut_{CUT}").estimates[0]
    assert e.magnitude == 1.0 and e.std_error == 0.0 and "discrete" in e.text()  # evaluated at its end, not fitted
