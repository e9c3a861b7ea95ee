"""Normalised sensitivities against finite differences; parameters that do not enter a figure
have zero sensitivity."""

import numpy as np
import pytest

import jaxsv
from jaxsv import parameters as P
from jaxsv.analysis import linearize, normalized_sensitivities, operating_point, servo_metrics

NAMES = ["feedback_spring.Kf", "armature.Ka", "spool.d_spool", "actuator.Mp", "lvdt.tau"]


def figures_of(valve):
    def figures(p):
        op = operating_point(valve, p, 0.0, throw=False)
        m = servo_metrics(linearize(valve, p, op, inputs=["current"], outputs=["x_v"]))
        return {"bw3": m.bandwidth_3dB_Hz, "bw90": m.bandwidth_90deg_Hz, "gain": m.gain0}

    return figures


@pytest.mark.extended  # every parameter by finite differences; gradients by mode against finite differences in tests/test_transforms.py
def test_sensitivities_equal_finite_differences(moog31):
    valve = jaxsv.OpenLoop(jaxsv.TwoStageValve(drive="current"))
    fig = figures_of(valve)
    s = normalized_sensitivities(fig, moog31, NAMES)
    assert s.parameters == tuple(NAMES) and s.figures == ("bw3", "bw90", "gain")
    for j, name in enumerate(NAMES[:3]):
        v0 = float(P.get(moog31, name))
        up, down = fig(P.replace(moog31, name, v0 * 1.001)), fig(P.replace(moog31, name, v0 / 1.001))
        for i, k in enumerate(s.figures):
            fd = (np.log(float(up[k])) - np.log(float(down[k]))) / (2 * np.log(1.001))
            np.testing.assert_allclose(s.matrix[i, j], fd, rtol=1e-4, atol=1e-8)
    # the actuator and the LVDT do not enter the open-loop valve's figures
    np.testing.assert_array_equal(s.matrix[:, 3:], 0.0)
    # the static gain goes as 1 / K_f to first order (K_t / ((r + b) K_f))
    assert -1.05 < s.matrix[2, 0] < -0.95
    assert s.ranked("gain")[0][0] == "feedback_spring.Kf"


def test_zero_valued_parameters_are_listed_not_divided(moog31):
    """A parameter at 0 has no logarithmic scale: it is listed as skipped, not divided by. On
    an analytic figure ``y = K_f^2 (1 + F_c)`` (F_c = 0 in moog31): d ln y / d ln K_f = 2 exactly;
    the valve's own figures are checked against finite differences in the extended test above."""
    def figures(p):
        return {"y": P.get(p, "feedback_spring.Kf") ** 2 * (1.0 + P.get(p, "spool.F_coulomb"))}

    s = normalized_sensitivities(figures, moog31, ["spool.F_coulomb", "feedback_spring.Kf"])
    assert s.skipped == ("spool.F_coulomb",) and s.parameters == ("feedback_spring.Kf",)
    np.testing.assert_allclose(np.asarray(s.matrix), [[2.0]], rtol=1e-12)
