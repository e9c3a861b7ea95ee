"""Seed 002 sec. 4.4: which coil is cut? `diagnose` on a simulated DREHSV step record (spool
position and the two systems' pilot flows) with coil 3 disconnected, every single cut coil a
(discrete) hypothesis; which coils the record cannot tell apart."""

import jax.numpy as jnp
import numpy as np

from experiments.common import output_dir, write_note
from identification.diagnosis import diagnose
from identification.experiments import TimeDomain
from jaxsv import apply_fault, load_params, simulate
from jaxsv.signals import Step
from jaxsv.valves.drehsv_family import closed_loop

CUT = "coil_cut_3"
OUTPUTS = {"x_v": 1e-6, "Q_pilot_1": 1e-3 / 60 * 0.003, "Q_pilot_2": 1e-3 / 60 * 0.003}  # noise: 1 um, 0.3 % of 1 L/min


def main():
    out = output_dir(__doc__)
    p = load_params("drehsv")
    system = closed_loop()
    step = {"current": Step(0.2e-3 / float(p.loop.command_gain), start=5e-3)}
    ts = jnp.linspace(0.0, 0.06, 121)
    faulty = apply_fault(p, CUT, 1.0)
    rec = simulate(system, faulty, step, ts)
    exp = TimeDomain(system, step, ts, {k: rec[k] for k in OUTPUTS}, dict(OUTPUTS), start="rest", name="step, coil 3 cut")
    candidates = [f"coil_cut_{k}" for k in range(1, 5)]
    d = diagnose(system, p, [exp], faults=candidates)
    chi2 = {h.name: h.chi2 for h in d.hypotheses}
    best = d.best
    tied = sorted(n for n, c in chi2.items() if abs(c - best.chi2) <= 1e-6 * max(1.0, best.chi2))
    rows = "\n".join(f"| {h.name} | {h.chi2:.4g} | {h.bic:.4g} | {h.posterior:.3g} |" for h in d.hypotheses)
    write_note(out / "seed002_diagnose_coil.md", "Seed 002: which coil is cut?", f"""
A 0.2 mm spool step command at 5 ms, 60 ms recorded at 121 samples: spool position (noise
1 um) and the pilot flows of hydraulic systems 1 and 2 (noise 0.3 % of 1 L/min), simulated with
`{CUT}` (coil 3, system 1) and diagnosed against 'no fault' and each single cut coil (discrete
faults: evaluated at the open circuit, no magnitude fitted). Produced by
`python -m experiments.seed002_diagnose_coil` in {d.seconds:.1f} s.

| hypothesis | chi2 | BIC | posterior |
|---|---|---|---|
{rows}

**Best:** {best.name}. **Cannot tell apart:** {", ".join(tied)} (equal chi2 to 1e-6). The spool
position alone cannot say which of the four coils is cut: the four channels are identical and
push one spool. The pilot flows tell the hydraulic system (a working flapper deflects and
changes its bridge's flow, a cut one stays centred), so the record isolates the pair of coils of
one system, coils 1 and 3 (system 1) or 2 and 4 (system 2), and no more: the two channels of a
system are the same valve seen from the spool and from the return line. Telling 1 from 3 needs a
per-coil measurement, e.g. the coil currents the amplifiers already have.
""")
    np.testing.assert_equal(CUT in tied, True)


if __name__ == "__main__":
    main()
