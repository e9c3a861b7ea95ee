"""Bench files with the quirks of real LabVIEW exports (made here, with the same quirks):
"- Plot N" headers with paired X/Y columns per plot, engineering notation in base units under
a prefixed header, range-dependent resolution, and files that `inspect` must not promise
more of than the readers deliver."""

import json

import numpy as np
import pytest

from identification.readers import BenchDataError, read_static_curve, read_table, read_time_history
from jaxsv import cli

GPM = 3.785411784e-3 / 60.0  # m^3/s

LABVIEW = (
    "Current (mA) - Plot 0\tFlow (GPM) - Plot 0\tCurrent (mA) - Plot 1\tFlow (GPM) - Plot 1\n"
    "-25.1m\t-2.5\t-20.0m\t-2.0\n"
    "-12.5m\t-1.2\t-10.0m\t-0.95\n"
    "0\t0.01\t0\t0.00\n"
    "12.5m\t1.3\t10.0m\t0.97\n"
    "25.0m\t2.5\t20.0m\t2.0\n"
    "25.1m\t2.5\t\t\n"
)


@pytest.fixture
def labview(tmp_path):
    p = tmp_path / "flow_plots.txt"
    p.write_text(LABVIEW)
    return p


def test_labview_plot_headers_pair_their_columns(labview):
    t = read_table(labview)
    cols = list(t.columns.values())
    assert [(c.quantity, c.plot) for c in cols] == [("current", 0), ("flow", 0), ("current", 1), ("flow", 1)]
    assert t.plots == [0, 1]
    curves = read_static_curve(labview, min_points=3)
    assert [c.label for c in curves] == ["Plot 0", "Plot 1"]
    assert curves[0].x.size == 6 and curves[1].x.size == 5  # the shorter plot's trailing blanks end it
    np.testing.assert_allclose(curves[1].y, np.array([-2.0, -0.95, 0.0, 0.97, 2.0]) * GPM)
    # a blank inside a plot is an error naming row and column
    bad = labview.with_name("gap.txt")
    bad.write_text(LABVIEW.replace("0\t0.00\n", "0\t\n"))
    with pytest.raises(BenchDataError, match=r"row 4, column 4 'Flow \(GPM\) - Plot 1': no value"):
        read_static_curve(bad, min_points=3)


def test_engineering_notation_under_a_prefixed_header_is_read_in_its_base_unit_and_said(labview):
    t = read_table(labview)
    cur = t.columns["Current (mA) - Plot 0"]
    np.testing.assert_allclose(cur.values, [-25.1e-3, -12.5e-3, 0.0, 12.5e-3, 25.0e-3, 25.1e-3])  # 25.1m = 25.1 mA
    assert cur.unit == "A"
    assert "engineering notation (e.g. '-25.1m') read in A" in cur.note and "1000x apart" in cur.note
    assert "--unit 'Current (mA) - Plot 0=mA'" in cur.note
    # the other reading, when asked for: the header's mA applies to 25.1m as well (25.1 uA)
    literal = read_table(labview, units={"Current (mA) - Plot 0": "mA"}).columns["Current (mA) - Plot 0"]
    np.testing.assert_allclose(literal.values, cur.values * 1e-3) and not literal.note
    # a header without a prefix (GPM) has nothing to contradict
    assert t.columns["Flow (GPM) - Plot 0"].note == ""
    # prefixes on some cells only are not the engineering format: multiples of the header's unit, said
    mixed = labview.with_name("mixed.csv")
    mixed.write_text("current (mA),flow (L/min)\n500u,1\n1.5,2\n2,3\n")
    col = read_table(mixed).columns["current (mA)"]
    np.testing.assert_allclose(col.values, [0.5e-6, 1.5e-3, 2e-3])
    assert "1 of 3 cells carry an SI prefix (e.g. '500u'), read as multiples of the header's mA" in col.note


def test_printed_resolution_gives_each_point_its_quantisation_noise(labview):
    c = read_static_curve(labview, min_points=3)[1]
    np.testing.assert_allclose(c.y_resolution, np.array([0.1, 0.01, 0.01, 0.01, 0.1]) * GPM)
    sigma = c.noise_estimate()
    assert np.all(sigma >= c.y_resolution / np.sqrt(12) * (1 - 1e-12))
    # white noise and quantisation add: the coarse points weigh less by their rounding error
    assert sigma[0] ** 2 - sigma[1] ** 2 == pytest.approx((0.1**2 - 0.01**2) / 12 * GPM**2, rel=1e-9)
    cur = read_table(labview).columns["Current (mA) - Plot 0"]
    np.testing.assert_allclose(cur.resolution, [1e-4, 1e-4, 1.0, 1e-4, 1e-4, 1e-4])  # "0": one unit of A


@pytest.mark.parametrize("body, refusal", [
    ("0,1,2\n0.1,1,nan\n" + "".join(f"{0.1 + k / 10},{k},{k}\n" for k in range(1, 12)), "row 3, column 3 'flow (L/min)': no value ('nan')"),
    ("".join(f"{k / 10},{k},{k}\n" for k in range(12)) + "0.5,1,1\n", "time does not increase"),
    ("0,1,2\n0.1,1,3\n", "2 points in segment '1'; a time history needs at least 10"),
])
def test_inspect_runs_the_readers_and_says_what_a_file_cannot_be_used_for(tmp_path, capsys, body, refusal):
    p = tmp_path / "run.csv"
    p.write_text("t (s),current (mA),flow (L/min)\n" + body)
    with pytest.raises(BenchDataError) as e:
        read_time_history(p)
    assert refusal in str(e.value)
    assert cli.main(["inspect", str(p)]) == 0
    out = capsys.readouterr().out
    assert f"cannot be read as time history: {e.value}" in out
    assert "reads as: time history" not in out
    assert cli.main(["inspect", str(p), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert "time history" not in d["reads_as"] and d["cannot_read_as"]["time history"] == str(e.value)


def test_inspect_shows_the_plots_and_what_each_use_reads(labview, capsys):
    assert cli.main(["inspect", str(labview)]) == 0
    out = capsys.readouterr().out
    assert "LabVIEW plots 0, 1" in out and "read in A, the unit of that notation" in out
    assert "reads as: static curve current -> flow (2 runs: Plot 0 (6 points), Plot 1 (5 points))" in out


def test_point_windows_choose_the_points_of_each_plot_and_never_hide_a_bad_cell(labview):
    from identification.readers import PointWindow

    plateau = PointWindow("current", -25e-3, 25e-3)  # the clipped 25.1 mA point of plot 0 left out
    curves = read_static_curve(labview, min_points=3, select=[plateau])
    assert [c.x.size for c in curves] == [4, 5] and [c.left_out for c in curves] == [2, 0]
    np.testing.assert_allclose(curves[0].x, [-12.5e-3, 0.0, 12.5e-3, 25.0e-3])
    # an exclusion leaves out its window (both ends included); ranges and exclusions combine
    null = PointWindow("flow", -0.05 * GPM, 0.05 * GPM, keep=False)
    c = read_static_curve(labview, min_points=3, select=[plateau, null])[1]
    np.testing.assert_allclose(c.x, [-20e-3, -10e-3, 10e-3, 20e-3]) and c.left_out == 1
    # a blank cell is not chosen away: the reader still names it
    bad = labview.with_name("gap.txt")
    bad.write_text(LABVIEW.replace("0\t0.00\n", "0\t\n"))
    with pytest.raises(BenchDataError, match=r"row 4, column 4 'Flow \(GPM\) - Plot 1': no value"):
        read_static_curve(bad, min_points=3, select=[null])
    # too few points left, and a window on a column the file lacks, are errors that say so
    with pytest.raises(BenchDataError, match=r"2 of 6 points are left by --range current=0:13mA; a static curve needs at least 3"):
        read_static_curve(labview, min_points=3, select=[PointWindow("current", 0.0, 13e-3, option="--range current=0:13mA")])
    with pytest.raises(BenchDataError, match="the file has no spool position column to choose points by"):
        read_static_curve(labview, min_points=3, select=[PointWindow("spool_position", 0.0, 1.0)])


def test_a_time_window_marks_the_samples_compared_and_keeps_the_command(tmp_path):
    from identification.experiments import TimeDomain
    from identification.readers import PointWindow
    from jaxsv.family import get_family

    p = tmp_path / "step.csv"
    t = np.arange(20) * 1e-3
    p.write_text("time (s),current (mA),spool position (um)\n"
                 + "".join(f"{a:.4g},{4.0 * (a >= 5e-3):g},{b:g}\n" for a, b in zip(t, np.arange(20.0))))
    glitch = PointWindow("time", 8e-3, 9e-3, keep=False)
    h, = read_time_history(p, select=[PointWindow("time", 2e-3, np.inf), glitch])
    assert h.time.size == 20 and h.keep.sum() == 16 and not h.keep[[0, 1, 8, 9]].any()
    import jaxsv

    system = get_family(jaxsv.load_params("moog31")).bench_systems()[0]  # no-load ports
    e = TimeDomain.from_history(system, h, noise={"spool_position": 1e-7})
    np.testing.assert_allclose(e.times, t[h.keep]) and e.size == 16
    np.testing.assert_allclose(e.measured["x_v"], np.arange(20.0)[h.keep] * 1e-6)
    assert float(e.inputs["current"](8.5e-3)) == pytest.approx(4e-3)  # the command through the gap is the record's
    with pytest.raises(BenchDataError, match="points of a time history are chosen by time windows only"):
        read_time_history(p, select=[PointWindow("current", 0.0, 1.0)])


@pytest.mark.parametrize("option, refusal", [
    ("--range=current=-20:20mA", "'-20' is without unit, but current is in A: e.g. current=1mA:"),
    ("--range=current=20mA:-20mA", "the window is empty (LO must be below HI)"),
    ("--exclude=currant=1mA:2mA", "unknown quantity 'currant'"),
    ("--range=flow=1bar:", "'1bar' is in Pa, but flow is in m^3/s"),
    ("--range=current", "write QUANTITY=LO:HI"),
    ("--range=current=:", "write LO:HI with units, either end may be empty"),
])
def test_point_options_refuse_what_they_cannot_read(labview, tmp_path, capsys, option, refusal):
    status = cli.main(["fit", str(labview), "--kind", "static", "--free", "ports.w", option, "--out", str(tmp_path / "o")])
    assert status == 2 and refusal in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_the_command_lines_windows_reach_every_file_of_a_static_fit(tmp_path):
    """``--range``/``--exclude`` and a file's own ``range=`` build the experiments of only the
    points chosen (the experiments a fit of this command line would compare)."""
    from identification.cli.fit import build_experiments
    from jaxsv.cli import _parser
    from jaxsv.cli.common import build_system

    flow, leak = tmp_path / "flow.csv", tmp_path / "leakage.csv"
    flow.write_text("current (mA),flow (L/min)\n" + "".join(f"{i},{0.4 * i}\n" for i in range(-20, 21, 2)))
    leak.write_text("current (mA),internal leakage (L/min)\n" + "".join(f"{i},{0.5 + 0.01 * abs(i)}\n" for i in range(-10, 11)))
    args = _parser()[0].parse_args(["fit", f"{flow}@range=-15mA:15mA", str(leak), "--kind", "static", "--free", "ports.w",
                                    "--range", "current=-8mA:", "--exclude", "current=-1mA:1mA"])
    system, drive, _, const = build_system(args)
    experiments, _ = build_experiments(args, system, drive, const)
    kept = {e.name: np.round(np.asarray(e.x) * 1e3, 9) for e in experiments}
    np.testing.assert_allclose(kept["flow.csv [1]"], [-8, -6, -4, -2, 2, 4, 6, 8, 10, 12, 14])
    np.testing.assert_allclose(kept["leakage.csv [1]"], [i for i in range(-8, 11) if abs(i) > 1])
