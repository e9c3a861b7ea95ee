"""The per-file set-up of a joint static fit (`FILE@KEY=VALUE,...`): each file's curve detected
from its columns or named, its ports following from the curve, and every wrong set-up refused
with exit status 2, a line naming the file, and nothing written (no model is compiled)."""

import pytest

from identification.cli.fit import file_setup
from jaxsv import cli
from jaxsv.cli.common import InputError

DP = "Valve pressure drop (psi)\tFlow (L/min)\n500\t14.1\n1000\t13.0\n2000\t10.5\n2500\t9.0\n3000\t7.6\n"
THREE = "Current (mA)\tFlow (L/min)\tLoad pressure (MPa)\n" + "".join(f"{i}\t{0.5 * i}\t{2 * i}\n" for i in range(-4, 5))


def test_a_file_name_and_its_set_up(tmp_path):
    assert file_setup("dp.txt@curve=valve_pressure_drop:flow,current=25mA") == (
        "dp.txt", {"curve": "valve_pressure_drop:flow", "current": "25mA"})
    assert file_setup("plain.txt") == ("plain.txt", {})
    odd = tmp_path / "run@a=b.txt"  # a file whose name looks like a set-up is a file
    odd.write_text("x")
    assert file_setup(str(odd)) == (str(odd), {})
    with pytest.raises(InputError, match="ports=shut: write open, loaded or blocked"):
        file_setup("f.txt@ports=shut")
    with pytest.raises(InputError, match="curve= is given twice"):
        file_setup("f.txt@curve=current:flow,curve=current:leakage")


@pytest.mark.parametrize("setup, text, message", [
    ("@colour=red", DP, "keys curve, ports, current, tare, polarity"),
    ("", DP, "a curve against valve pressure drop needs its fixed current: "),
    ("@current=25V", DP, "give a current, e.g. current=25mA"),
    ("@current=25mA,ports=blocked", DP, "needs the ports open to a load (ports=open or loaded), not blocked"),
    ("", THREE, "several static curves found (current:flow, current:load_pressure, load_pressure:flow); name it: "),
    ("@curve=time:flow", THREE, "the curve's x must be the drive (current; set --drive) or a pressure"),
    ("@polarity=upside-down", DP, "polarity=upside-down: write as-read, reversed or auto"),
])
def test_a_wrong_set_up_is_refused_naming_the_file(tmp_path, capsys, setup, text, message):
    data = tmp_path / "bench.txt"
    data.write_text(text)
    out = tmp_path / "fit"
    assert cli.main(["fit", f"{data}{setup}", "--kind", "static", "--free", "ports.w", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(data) in err, err
    assert not out.exists()


def test_fitted_nuisances_are_refused_where_nothing_fits_them(tmp_path, capsys):
    data = tmp_path / "bench.txt"
    data.write_text(THREE)
    assert cli.main(["diagnose", f"{data}@curve=current:flow,tare=fit", "--kind", "static", "--out", str(tmp_path / "d")]) == 2
    assert "fitted tares and polarities are for 'jaxsv fit'" in capsys.readouterr().err
