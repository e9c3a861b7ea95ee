"""Seed 000 Fig. 4: frequency-response operation envelope of the servovalve over a grid of
0-100 C and 500-3000 psi with MIL-H-5606, and the bandwidth table over that grid.

The servovalve is voltage-driven as in seed 000 eq. 1 (coil, torque motor, pilot, spool; open
ports); the response is spool position per coil voltage, normalised to its steady-state gain.
Every grid point is solved for its null operating point, linearised and evaluated in one
vmapped computation.
"""

import jax.numpy as jnp
import numpy as np

from experiments.common import output_dir, write_note
from jaxsv import OpenLoop, TwoStageValve, io, load_params, plotting
from jaxsv.analysis import frequency_envelope

PSI = 6894.757293168361


def main():
    out = output_dir(__doc__)
    p = load_params("moog31")
    T_C = np.linspace(0.0, 100.0, 11)
    P_psi = np.linspace(500.0, 3000.0, 11)
    axes = {"supply.temperature": T_C + 273.15, "supply.pressure": P_psi * PSI}
    f = jnp.logspace(0.0, np.log10(2000.0), 200)
    system = OpenLoop(TwoStageValve(drive="voltage"))
    env = frequency_envelope(system, p, axes, input="voltage", output="x_v", freq_Hz=f)
    io.write_csv(out / "seed000_fig04.csv", {
        "freq_Hz": env.freq_Hz, "magnitude_min_dB": env.magnitude_min_dB, "magnitude_max_dB": env.magnitude_max_dB,
        "magnitude_nominal_dB": env.nominal.magnitude_dB, "phase_min_deg": env.phase_min_deg,
        "phase_max_deg": env.phase_max_deg, "phase_nominal_deg": env.nominal.phase_deg}, overwrite=True)
    plotting.plot_envelope(env, out / "seed000_fig04.png", overwrite=True,
                           title="Servovalve x_v / e_g envelope, 0-100 C x 500-3000 psi, MIL-H-5606")
    bw3 = np.asarray(env.points.metrics.bandwidth_3dB_Hz)
    bw90 = np.asarray(env.points.metrics.bandwidth_90deg_Hz)
    grids = np.meshgrid(T_C, P_psi, indexing="ij")
    io.write_csv(out / "seed000_bandwidth_table.csv", {"temperature_degC": grids[0].ravel(), "supply_psi": grids[1].ravel(),
                 "bandwidth_3dB_Hz": bw3.ravel(), "bandwidth_90deg_Hz": bw90.ravel()}, overwrite=True)
    pick_T, pick_P = [0, 2, 4, 6, 8, 10], [0, 2, 4, 6, 8, 10]
    head = "| T \\ Ps | " + " | ".join(f"{P_psi[j]:.0f} psi" for j in pick_P) + " |"
    sep = "|---" * (len(pick_P) + 1) + "|"
    rows = "\n".join(f"| {T_C[i]:.0f} C | " + " | ".join(f"{bw3[i, j]:.0f} / {bw90[i, j]:.0f}" for j in pick_P) + " |"
                     for i in pick_T)
    write_note(out / "seed000_fig04.md", "Seed 000 Fig. 4: frequency-response envelope", f"""
The voltage-driven servovalve (seed 000 eqs. 1-7, `moog31`, open ports) on a grid of
{T_C.size} temperatures (0-100 C) x {P_psi.size} supply pressures (500-3000 psi) with
MIL-H-5606 properties ({env.n_failed} of {T_C.size * P_psi.size} points failed). Produced by
`python -m experiments.seed000_fig04_envelope`; the band is the min-max over the grid, the
line the nominal point (40 C, 3000 psi). Also written: `seed000_bandwidth_table.csv`.

- -3 dB amplitude bandwidth over the grid: **{env.bandwidth_3dB_Hz[0]:.0f} to {env.bandwidth_3dB_Hz[1]:.0f} Hz**
  (nominal {float(env.nominal.metrics.bandwidth_3dB_Hz):.0f} Hz)
- -90 deg phase bandwidth over the grid: **{env.bandwidth_90deg_Hz[0]:.0f} to {env.bandwidth_90deg_Hz[1]:.0f} Hz**
  (nominal {float(env.nominal.metrics.bandwidth_90deg_Hz):.0f} Hz)

Bandwidths -3 dB / -90 deg [Hz] over the grid (a subset of the table):

{head}
{sep}
{rows}

**Against the paper.** Seed 000 builds this envelope to serve as the robustness requirement of
a fault monitor ("a normal system response variation cannot be interpreted as a faulty
behavior") and shows it as a band of magnitude and phase; it gives no numbers. The same
structure appears here. The supply pressure dominates: at 40 C the -3 dB bandwidth goes from
{bw3[4, 0]:.0f} Hz at 500 psi to {bw3[4, -1]:.0f} Hz at 3000 psi (the pilot flow gain grows with
the square root of the pressure drop). Temperature matters far less for this valve: at 3000 psi
the bandwidth changes by {100 * (bw3[:, -1].max() / bw3[:, -1].min() - 1):.1f} % over 0-100 C (through
density, viscosity at the pilot orifices and bulk modulus; the valve's orifices stay turbulent at
these viscosities). The band widens with frequency because every curve is normalised to its
own steady-state gain.
""")


if __name__ == "__main__":
    main()
