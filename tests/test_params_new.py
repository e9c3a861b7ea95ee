"""``jaxsv params new``: a valve sized from its catalogue, and its datasheet reproducing the figures."""

import contextlib
import io
import json
import math

import pytest

from jaxsv import cli, load_params, read_param_file, units
from jaxsv.params.catalogue import CatalogueFigures, SizingError, size_valve

pytestmark = pytest.mark.slow  # a sizing and a datasheet compile for about a minute each

GPM, PSI = float(units.to_si(1.0, "gpm")), float(units.to_si(1.0, "psi"))
NEW = ["--from", "moog31", "--rated-current", "25mA", "--rated-flow", "2.5gpm@1000psi", "--supply-pressure", "3000psi"]


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """The issue's example, written over an older file with --overwrite: (path, stdout)."""
    path = tmp_path_factory.mktemp("new") / "valve25.toml"
    path.write_text("an older draft")
    out = io.StringIO()  # a module fixture cannot take capsys
    with contextlib.redirect_stdout(out):
        rc = cli.main(["params", "new", str(path), *NEW, "--bandwidth-90deg", "150Hz", "--overwrite", "--quiet"])
    assert rc == 0
    return path, out.getvalue()


@pytest.fixture(scope="module")
def sheet(made):
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert cli.main(["datasheet", "--params", str(made[0]), "--json", "--quiet"]) == 0
    return json.loads(out.getvalue())


def test_datasheet_reproduces_the_catalogue(made, sheet):
    assert sheet["rated_current_mA"] == pytest.approx(25.0)
    assert sheet["rated_flow_L_min"] == pytest.approx(float(units.from_si(2.5 * GPM, "L/min")), rel=0.02)
    assert sheet["bandwidth_90deg_Hz"] == pytest.approx(150.0, rel=0.05)
    assert sheet["conditions"]["supply_pressure_MPa"] == pytest.approx(3000 * PSI / 1e6)
    # what params new printed is what the datasheet computes
    printed = made[1]
    assert f"rated flow       {sheet['rated_flow_L_min']:.5g} L/min" in printed
    assert f"90-deg bandwidth {sheet['bandwidth_90deg_Hz']:.5g} Hz (asked 150 Hz)" in printed


def test_file_scales_the_coil_and_says_so(made):
    pf, base = read_param_file(made[0]), read_param_file("moog31")
    p, b = pf.params, base.params
    assert pf.meta["name"] == p.name == "valve25" and "sized by jaxsv params new" in pf.meta["description"]
    tm, tb = p.torque_motor, b.torque_motor
    assert float(tm.i_rated) == pytest.approx(25e-3)
    assert float(tm.Nc * tm.i_rated) == pytest.approx(float(tb.Nc * tb.i_rated), rel=1e-12)  # rated ampere-turns
    assert float(tm.Kt * tm.i_rated) == pytest.approx(float(tb.Kt * tb.i_rated), rel=1e-12)  # torque at rated current
    assert float(tm.Rc * tm.i_rated**2) == pytest.approx(float(tb.Rc * tb.i_rated**2), rel=1e-12)  # rated power
    assert float(tm.Rc / tm.Lc) == pytest.approx(float(tb.Rc / tb.Lc), rel=1e-12)  # electrical corner
    # rated opening K_t i / ((r+b) K_f) and the spool travel scaled with it
    kf_ratio = float(b.feedback_spring.Kf / p.feedback_spring.Kf)
    assert float(p.spool.xv_max) == pytest.approx(float(b.spool.xv_max) * kf_ratio, rel=1e-12)
    changed = {"torque_motor.i_rated", "torque_motor.Nc", "torque_motor.Rc", "torque_motor.Lc", "supply.pressure",
               "ports.w", "feedback_spring.Kf", "spool.xv_max"}
    for name, note in pf.sources.items():
        if name in changed:
            assert "sized by `params new` from moog31" in note, name
        else:
            assert note == base.sources[name], name
    assert "A-turns kept" in pf.sources["torque_motor.Nc"] and "Nc^2" in pf.sources["torque_motor.Rc"]
    assert "2.5 gpm" in pf.sources["ports.w"] and "1000 psi" in pf.sources["ports.w"] and "Merritt" in pf.sources["ports.w"]
    assert "150 Hz" in pf.sources["feedback_spring.Kf"]


def test_api_sizes_the_ports_by_merritts_orifice_equation():
    """A 15 mA, 5 L/min at 70 bar valve at 210 bar, no bandwidth asked: the spring stays, the
    port width is Merritt's w = Q / (C_d x_v sqrt(dp / rho)) at the rated opening, within the
    model's leakage and edge smoothing."""
    fig = CatalogueFigures(rated_current=15e-3, rated_flow=5e-3 / 60, rated_drop=70e5, supply_pressure=210e5)
    sized = size_valve("moog31", fig, name="v15")
    p, b = sized.params, load_params("moog31")
    assert p.name == "v15" and "feedback_spring.Kf" not in sized.changed
    assert float(p.feedback_spring.Kf) == float(b.feedback_spring.Kf) and float(p.spool.xv_max) == float(b.spool.xv_max)
    assert sized.achieved["rated_flow_L_min"] == pytest.approx(5.0, rel=2e-3)
    assert math.isfinite(sized.achieved["bandwidth_90deg_Hz"])
    x_v = float(p.torque_motor.Kt * p.torque_motor.i_rated / (p.feedback_spring.arm * p.feedback_spring.Kf))
    assert sized.achieved["rated_opening_mm"] == pytest.approx(x_v * 1e3)
    rho = float(p.fluid.density(p.supply.temperature, 35e5))  # at the mean port pressure of the rated test
    merritt = fig.rated_flow / (float(p.ports.Cd) * x_v * math.sqrt(70e5 / rho))
    assert float(p.ports.w) == pytest.approx(merritt, rel=0.03)
    assert "5 L/min" in sized.sources["ports.w"] and "70 bar" in sized.sources["ports.w"]
    assert float(p.supply.pressure) == 210e5


def test_api_refuses_other_families_and_unreachable_figures():
    with pytest.raises(SizingError, match="ddv valve; catalogue sizing rules exist for the two_stage family only"):
        size_valve("ddv", CatalogueFigures(25e-3, 1e-4, 7e6), name="x")
    with pytest.raises(SizingError, match="rated-flow valve drop .* exceeds the supply pressure"):
        size_valve("moog31", CatalogueFigures(25e-3, 1e-4, 300e5, supply_pressure=210e5), name="x")
    with pytest.raises(SizingError, match="must be a positive number"):
        size_valve("moog31", CatalogueFigures(-1e-3, 1e-4, 7e6), name="x")


@pytest.mark.parametrize("change, message", [
    ({"--rated-current": "25"}, "--rated-current '25': give the unit, e.g. 25mA"),
    ({"--rated-current": "25mm"}, "--rated-current '25mm': the unit measures m, expected a unit of A"),
    ({"--rated-current": "-5mA"}, "--rated-current '-5mA': must be > 0"),
    ({"--rated-current": "100A"}, "torque_motor.i_rated = 100 A is outside its physical range"),
    ({"--rated-flow": "2.5gpm"}, "--rated-flow '2.5gpm': write FLOW@DROP, e.g. 2.5gpm@1000psi"),
    ({"--rated-flow": "2.5gpm@"}, "write FLOW@DROP"),
    ({"--rated-flow": "2.5gpm@1000"}, "(drop after @) '1000': give the unit"),
    ({"--rated-flow": "2.5gpmm@1000psi"}, "unknown unit"),
    ({"--rated-flow": "2.5gpm@5000psi"}, "rated-flow valve drop 344.7 bar (5000 psi) exceeds the supply pressure"),
    ({"--supply-pressure": "3000"}, "--supply-pressure '3000': give the unit"),
    ({"--supply-pressure": "1e9psi"}, "supply.pressure = "),
    ({"--bandwidth-90deg": "150"}, "--bandwidth-90deg '150': give the unit, e.g. 150Hz"),
    ({"--bandwidth-90deg": "20kHz"}, "90-deg bandwidth 20000 Hz is above 5000 Hz"),
    ({"--from": "ddv"}, "catalogue sizing rules exist for the two_stage family only"),
    ({"--from": "nosuch"}, "no parameter file 'nosuch'"),
])
def test_cli_refusals(tmp_path, capsys, change, message):
    given = {**dict(zip(NEW[::2], NEW[1::2])), "--bandwidth-90deg": "150Hz", **change}
    path = tmp_path / "v.toml"
    args = [f"{opt}={value}" for opt, value in given.items()]  # "=": -5mA is a value, not an option
    assert cli.main(["params", "new", str(path), *args]) == 2  # refused before any progress line
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxsv: error: ") and message in err[0], err
    assert not path.exists()


def test_datasheet_rated_drop_needs_its_unit(capsys):
    assert cli.main(["datasheet", "--params", "moog31", "--rated-drop", "70"]) == 2
    assert "--rated-drop '70': give the unit, e.g. 70bar" in capsys.readouterr().err


def test_cli_never_overwrites_and_needs_new(tmp_path, capsys):
    path = tmp_path / "mine.toml"
    path.write_text("precious")
    assert cli.main(["params", "new", str(path), *NEW]) == 2
    assert path.read_text() == "precious" and "refusing to overwrite" in capsys.readouterr().err
    assert cli.main(["params", "new", *NEW]) == 2  # no NAME
    assert "params new: give the new set's NAME" in capsys.readouterr().err
    assert cli.main(["params", "moog31", "--rated-current", "25mA"]) == 2
    assert "--rated-current: only with 'jaxsv params new NAME --from BASE ...'" in capsys.readouterr().err
    assert cli.main(["params", "new", str(tmp_path / "x"), "--rated-current", "25mA"]) == 2
    assert "params new: give --from, --rated-flow" in capsys.readouterr().err
