"""Parameter files: loading, validation messages, saving and reloading."""

import math

import numpy as np
import pytest

import jaxsv
from jaxsv import parameters as P
from jaxsv.params import read_param_file, save_params

BUILTIN = jaxsv.params.resources.files("jaxsv.params").joinpath("data", "moog31.toml").read_text()


def write(tmp_path, text, name="p.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_builtins_load_with_units_converted_and_sources(moog31):
    assert "moog31" in jaxsv.available_params()
    pf = read_param_file("moog31")
    assert float(moog31.supply.pressure) == pytest.approx(3000 * 6894.757293168361)
    assert float(moog31.supply.temperature) == pytest.approx(313.15)
    assert float(moog31.spool.jet_angle) == pytest.approx(math.pi / 2)
    assert float(moog31.spool.Mv) == pytest.approx(2e-3)
    assert pf.sources["supply.pressure"].startswith("[a]")
    for name in P.names(moog31):  # every value has a source
        assert pf.sources.get(name), name


def test_unknown_parameter_is_named_with_a_suggestion(tmp_path):
    f = write(tmp_path, BUILTIN.replace("Kf = {", "Kff = {"))
    with pytest.raises(P.ParameterError, match=r"\[feedback_spring\]: unknown parameter 'Kff'; did you mean Kf"):
        read_param_file(f)


def test_negative_volume_is_out_of_range(tmp_path):
    f = write(tmp_path, BUILTIN.replace('Vv0 = { value = 0.1,', 'Vv0 = { value = -0.1,'))
    with pytest.raises(P.ParameterError, match=r"\[spool\]\.Vv0 = -0.1 cm\^3 .* outside its physical range"):
        read_param_file(f)


def test_wrong_unit_quantity_and_unknown_unit(tmp_path):
    f = write(tmp_path, BUILTIN.replace('Mv = { value = 2.0, unit = "g"', 'Mv = { value = 2.0, unit = "mm"'))
    with pytest.raises(P.ParameterError, match=r"\[spool\]\.Mv: unit 'mm' measures m, expected a unit of kg"):
        read_param_file(f)
    f = write(tmp_path, BUILTIN.replace('Mv = { value = 2.0, unit = "g"', 'Mv = { value = 2.0, unit = "grams"'))
    with pytest.raises(P.ParameterError, match="unknown unit 'grams'"):
        read_param_file(f)


def test_missing_value_section_and_meta(tmp_path):
    lines = [ln for ln in BUILTIN.splitlines() if not ln.startswith("Bv =")]
    with pytest.raises(P.ParameterError, match=r"\[spool\]: missing Bv"):
        read_param_file(write(tmp_path, "\n".join(lines)))
    with pytest.raises(P.ParameterError, match="unknown section 'spoool'"):
        read_param_file(write(tmp_path, BUILTIN.replace("[spool]", "[spoool]")))
    with pytest.raises(P.ParameterError, match=r"needs a \[meta\] table"):
        read_param_file(write(tmp_path, BUILTIN.replace("[meta]", "[metadata]")))
    with pytest.raises(P.ParameterError, match="no parameter file"):
        read_param_file(tmp_path / "nope.toml")


def test_bare_number_is_refused(tmp_path):
    f = write(tmp_path, BUILTIN.replace('Bv = { value = 1.0, unit = "N s/m", source = "[estimate] mu pi d L / c ~ 0.75" }', "Bv = 1.0"))
    with pytest.raises(P.ParameterError, match="give a value with its unit"):
        read_param_file(f)


def test_save_and_reload_round_trip(tmp_path, moog31):
    out = save_params(moog31, tmp_path / "copy.toml", sources={"spool.Mv": "weighed"})
    back = read_param_file(out)
    for item in P.table(moog31):
        assert float(P.get(back.params, item.name)) == float(item.value), item.name
    assert back.sources["spool.Mv"] == "weighed"
    assert back.params.fluid.name == moog31.fluid.name
    with pytest.raises(FileExistsError):
        save_params(moog31, out)


def test_name_api(moog31):
    assert "spool.Mv" in P.names(moog31)
    i = P.info(moog31, "spool.Mv")
    assert i.unit == "kg" and i.bounds[0] > 0 and "mass" in i.doc
    p = P.replace(moog31, "spool.Mv", 3e-3)
    assert float(p.spool.Mv) == 3e-3 and float(moog31.spool.Mv) == 2e-3
    with pytest.raises(P.ParameterError, match="unknown parameter 'spool.M'.*spool.Mv"):
        P.get(moog31, "spool.M")
    with pytest.raises(P.ParameterError, match="outside its physical range"):
        P.replace(moog31, "spool.Vv0", -1e-7)


def test_constructing_a_section_checks_ranges():
    with pytest.raises(P.ParameterError, match="LVDT.tau = -1 s is outside"):
        jaxsv.components.LVDT(K_lvdt=200.0, tau=-1.0)
    lvdt = jaxsv.components.LVDT(K_lvdt=200.0, tau=1e-3)
    assert np.asarray(lvdt.tau).dtype == np.float64


def test_seed001_bench_overrides_its_base(moog31):
    pf = read_param_file("seed001_bench")
    p = pf.params
    assert float(p.supply.pressure) == pytest.approx(18.6e6)
    assert float(p.supply.temperature) == pytest.approx(305.15)
    assert float(p.actuator.Ap) == pytest.approx(3.613e-4) and float(p.actuator.Mp) == pytest.approx(0.9)
    assert float(p.controller.K_p) == 1.0 and p.fluid.name == "ISO VG 32"
    assert float(p.spool.jet_angle) == pytest.approx(np.deg2rad(69.0))  # seed 001 carries flow forces
    assert float(p.pilot.DN1) == float(moog31.pilot.DN1)  # the valve comes from the base set
    assert pf.sources["supply.pressure"].startswith("[b]") and pf.sources["pilot.DN1"]
    assert pf.meta["base"] == "moog31"
