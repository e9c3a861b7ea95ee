"""The bench-data readers on a corpus of messy but valid exports (exact SI values), on
malformed files (an exact error naming file, row and column), the unit spellings bench
exports use, and ``jaxsv inspect``. No JAX computation: this file runs in seconds."""

import json
import math

import numpy as np
import pytest

from identification.readers import (
    QUANTITIES,
    BenchDataError,
    read_frequency_response,
    read_static_curve,
    read_table,
    read_time_history,
)
from jaxsv import cli, units

INCH = 0.0254
PSI = 6894.757293168361
GALLON = 3.785411784e-3
LPM = 1e-3 / 60.0
GPM = GALLON / 60.0
IN3 = INCH**3
DEG = math.pi / 180.0


def write(tmp_path, name, text, *, encoding="utf-8", newline="\n"):
    """Write ``text`` (lines joined with ``newline``) as a bench file; returns its path as str."""
    p = tmp_path / name
    p.write_bytes(text.replace("\n", newline).encode(encoding))
    return str(p)


def near(actual, expected):
    np.testing.assert_allclose(np.asarray(actual, dtype=float), np.asarray(expected, dtype=float), rtol=1e-13, atol=0)


def raises(path_or_call, message, **kw):
    """The reader call fails with exactly ``message``."""
    with pytest.raises(BenchDataError) as e:
        path_or_call(**kw)
    assert str(e.value) == message
    assert "\n" not in str(e.value)


# ------------------------------------------------------------------ valid, messy exports


def test_semicolon_decimal_comma_bom_crlf_comments_prefixes_text_column(tmp_path):
    p = write(tmp_path, "rig3.csv", "\ufeff# exported by BenchLab 4.2\n"
              "% valve S/N 1234, rig 3\n"
              "Time (ms);Current [mA];Spool pos (um);P_A psi;Flow [GPM];Remark;\n"
              "0;0,5;25,1m;3k;1e-3;start;\n"
              '1;"1,5";2;3000,5;0,1;;\n'
              "2;2,25;3;2,9k;-0,2\n"
              "3;-1e-1;4,5;1e3;.5;end;\n", newline="\r\n")
    t = read_table(p)
    assert (t.delimiter, t.decimal_comma, t.header_row) == (";", True, 3)
    assert list(t.rows) == [4, 5, 6, 7]
    q = {c.header: c.quantity for c in t.columns.values()}
    assert q == {"Time (ms)": "time", "Current [mA]": "current", "Spool pos (um)": "spool_position",
                 "P_A psi": "pressure_A", "Flow [GPM]": "flow", "Remark": None}
    c = t.columns
    near(c["Time (ms)"].values, [0.0, 1e-3, 2e-3, 3e-3])
    near(c["Current [mA]"].values, [0.5e-3, 1.5e-3, 2.25e-3, -0.1e-3])
    near(c["Spool pos (um)"].values, [25.1e-3 * 1e-6, 2e-6, 3e-6, 4.5e-6])
    near(c["P_A psi"].values, [3000 * PSI, 3000.5 * PSI, 2900 * PSI, 1000 * PSI])
    near(c["Flow [GPM]"].values, [1e-3 * GPM, 0.1 * GPM, -0.2 * GPM, 0.5 * GPM])
    assert np.isnan(c["Remark"].values).all()  # text in a column no reader uses
    assert [(x.unit, x.si_unit) for x in c.values()] == [("ms", "s"), ("mA", "A"), ("um", "m"), ("psi", "Pa"),
                                                          ("GPM", "m^3/s"), ("1", "1")]
    (h,) = read_time_history(p, min_points=4)
    near(h.time, [0.0, 1e-3, 2e-3, 3e-3])
    assert set(h.signals) == {"current", "spool_position", "pressure_A", "flow"}
    near(h.signals["flow"], c["Flow [GPM]"].values)


def test_comma_file_imperial_units_and_quoted_numbers(tmp_path):
    p = write(tmp_path, "imperial.csv", 'Time (s),Command (mA),Ram [in],Q (in3/s),Temp (degF),Supply (psig),"P_L (bar)"\n'
              '0,"0",0,0,100,3000,1\n'
              '"0.001",5,"0.5",1.5,"104",3000,2\n'
              "0.002,10,1,3,212,3000,3\n")
    t = read_table(p)
    assert t.delimiter == "," and not t.decimal_comma
    c = t.columns
    assert [x.quantity for x in c.values()] == ["time", "current", "ram_position", "flow", "temperature",
                                                 "supply_pressure", "load_pressure"]
    near(c["Command (mA)"].values, [0.0, 5e-3, 10e-3])
    near(c["Ram [in]"].values, [0.0, 0.5 * INCH, INCH])
    near(c["Q (in3/s)"].values, [0.0, 1.5 * IN3, 3 * IN3])
    near(c["Temp (degF)"].values, [(100 - 32) / 1.8 + 273.15, (104 - 32) / 1.8 + 273.15, 373.15])
    near(c["Supply (psig)"].values, [3000 * PSI] * 3)
    near(c["P_L (bar)"].values, [1e5, 2e5, 3e5])


def test_jaxsv_own_headers_and_din_and_space_units(tmp_path):
    p = write(tmp_path, "own.csv", "time_s,current_mA,x_v_mm,Q_L_L_min,P_A_MPa,gain_m_A,I / mA,e_g_V,P_B kPa\n"
              "0,1,0.1,2,3,0.03,4,5,6\n0.5,2,0.2,4,6,0.03,8,10,12\n")
    c = read_table(p).columns
    assert [(x.name, x.quantity, x.unit) for x in c.values()] == [
        ("time", "time", "s"), ("current", "current", "mA"), ("x_v", "spool_position", "mm"), ("Q_L", "flow", "L/min"),
        ("P_A", "pressure_A", "MPa"), ("gain", "magnitude", "m/A"), ("I", None, "mA"), ("e_g", "voltage", "V"),
        ("P_B", "pressure_B", "kPa")]
    assert c["I / mA"].note == "a second current column ('current_mA' is used)"
    near(c["Q_L_L_min"].values, [2 * LPM, 4 * LPM])
    near(c["gain_m_A"].values, [0.03, 0.03])
    near(c["P_B kPa"].values, [6e3, 12e3])


def test_tab_frequency_response_sweeps_separated_by_blank_lines(tmp_path):
    p = write(tmp_path, "bode.txt", "frequency_Hz\tMagnitude (dB)\tPhase (deg)\tCoherence\tAmplitude (mV)\t\n"
              "1\t0\t-1\t0.99\t100\t\n2\t-1\t-2\t0.98\t100\t\n5\t-3\t-45\t0.97\t100\t\n"
              "\n\n"
              "1\t0.5\t-2\t0.9\t500\n2\t-0.5\t-4\t0.95\t500\n5\t-6,5\t-90\t1\t500\n10\t-20\t-180\t0.5\t500\n")
    t = read_table(p)
    assert t.delimiter == "\t" and t.decimal_comma  # "-6,5": a tab file may use decimal commas
    assert [list(t.rows[ix]) for ix in t.segments] == [[2, 3, 4], [7, 8, 9, 10]]
    a, b = read_frequency_response(p)
    near(a.freq_Hz, [1, 2, 5])
    near(a.magnitude, [1.0, 10 ** (-1 / 20), 10 ** (-3 / 20)])
    near(a.phase, [-DEG, -2 * DEG, -45 * DEG])
    near(a.coherence, [0.99, 0.98, 0.97])
    assert a.amplitude == pytest.approx(0.1, rel=1e-15) and a.relative and a.source == p
    near(b.magnitude, [10 ** (0.5 / 20), 10 ** (-0.5 / 20), 10 ** (-6.5 / 20), 0.1])
    assert b.amplitude == pytest.approx(0.5, rel=1e-15)
    near(np.angle(b.complex), b.phase)


def test_sweeps_by_repeated_header_ratio_magnitude_and_downward_sweep(tmp_path):
    p = write(tmp_path, "gain.csv", "Freq (Hz),Gain (mm/mA),Phase [deg]\n"
              "100,0.02,-30\n10,0.03,-3\n1,0.03,-0.3\n"
              "Freq (Hz),Gain (mm/mA),Phase [deg]\n"
              "1,0.015,-0.5\n10,0.015,-5\n")
    a, b = read_frequency_response(p, min_points=2)
    assert (a.label, b.label) == ("1", "2")
    near(a.freq_Hz, [1, 10, 100])  # swept down: reversed
    near(a.magnitude, [0.03, 0.03, 0.02])  # mm/mA = m/A
    near(a.phase, [-0.3 * DEG, -3 * DEG, -30 * DEG])
    assert not a.relative and a.coherence is None and a.amplitude is None
    assert read_table(p).columns["Gain (mm/mA)"].si_unit == "m/A"
    near(b.freq_Hz, [1, 10])


@pytest.mark.parametrize("column, rows, labels", [
    ("sweep", ["1", "1", "1", "2", "2", "2"], ["1", "2"]),
    ("Run no", ["up", "", "", "down", "", ""], ["up", "down"]),  # text labels, in the first row of a run only
])
def test_sweeps_labelled_by_a_sweep_column(tmp_path, column, rows, labels):
    freq = [1, 2, 3, 1, 2, 3]
    text = f"Frequency [Hz],{column},Mag (dB),Phase (deg)\n" + "".join(f"{f},{r},{-f},{-10 * f}\n" for f, r in zip(freq, rows))
    p = write(tmp_path, "sweep.csv", text)
    t = read_table(p)
    assert t.columns[column].quantity == "sweep"
    out = read_frequency_response(p)
    assert [r.label for r in out] == labels
    for r in out:
        near(r.freq_Hz, [1, 2, 3])


def test_sweeps_labelled_by_a_changing_amplitude(tmp_path):
    p = write(tmp_path, "amps.csv", "f (Hz);Input amplitude (mA);|H| (dB);Phase (deg);Coh (%)\n"
              "1;0,5;0;-1;99\n2;0,5;0;-2;98\n1;1;-1;-1;97\n2;1;-1;-2;96\n1;2;-2;-1;95\n2;2;-2;-2;100\n")
    out = read_frequency_response(p, min_points=2)
    assert [r.label for r in out] == ["0.0005 A", "0.001 A", "0.002 A"]
    near([r.amplitude for r in out], [0.5e-3, 1e-3, 2e-3])
    near(out[0].coherence, [0.99, 0.98])
    near(out[2].coherence, [0.95, 1.0])


def test_separators_excel_blank_rows_comment_and_title_lines(tmp_path):
    p = write(tmp_path, "runs.csv", "Bench export\nTime (ms),Current (mA),Ram pos (mm),\n"
              "Run A\n0,0,0,\n1,1,1,\n,,,\n"
              "2,2,2,\n3,3,3,\n# second half\n4,4,4,\n5,5,5,\n"
              "Run C\n6,6,6,\n7,7,7,\n")
    t = read_table(p)
    assert t.header_row == 2
    assert t.segment_labels == ["Run A", "2", "3", "Run C"]
    assert [list(t.rows[ix]) for ix in t.segments] == [[4, 5], [7, 8], [10, 11], [13, 14]]
    out = read_time_history(p, min_points=2)
    near(out[3].time, [6e-3, 7e-3])
    near(out[3].signals["ram_position"], [6e-3, 7e-3])


def test_static_curve_up_and_down_and_other_static_curves(tmp_path):
    i = [-10, -5, 0, 5, 10, 5, 0, -5, -10]
    text = "Current (mA),Flow (LPM),dP (psi),Leakage (cu in/s),Temp (°C)\n" + "".join(
        f"{x},{2 * x},{300 * x},{0.1 + abs(x) / 100},40\n" for x in i)
    p = write(tmp_path, "static.csv", text)
    (flow,) = read_static_curve(p)  # one curve: a bench runs up and down
    assert (flow.x_quantity, flow.y_quantity) == ("current", "flow")
    near(flow.x, np.array(i) * 1e-3)
    near(flow.y, np.array(i) * 2 * LPM)
    (dp,) = read_static_curve(p, y="load_pressure")
    near(dp.y, np.array(i) * 300 * PSI)
    (leak,) = read_static_curve(p, y="leakage")
    near(leak.y, (0.1 + np.abs(i) / 100) * IN3)
    (pq,) = read_static_curve(p, x="load_pressure", y="flow")
    near(pq.x, dp.y)
    near(read_table(p).columns["Temp (°C)"].values, [313.15] * 9)


def test_column_mapping_and_unit_override_for_bare_headers(tmp_path):
    p = write(tmp_path, "daq.csv", "Ch1,Ch2,Ch3,Ch4\n" + "".join(f"{k},{k * 2},{k * 3},x\n" for k in range(10)))
    t = read_table(p)
    assert {c.quantity for c in t.columns.values()} == {None}
    with pytest.raises(BenchDataError, match=r"no time column for a time history"):
        read_time_history(p)
    cols = {"time": "Ch1", "current": "Ch2", "spool_position": "Ch3"}
    (h,) = read_time_history(p, columns=cols, units={"Ch1": "ms", "Ch2": "mA", "Ch3": "um"})
    near(h.time, np.arange(10) * 1e-3)
    near(h.signals["current"], np.arange(10) * 2e-3)
    near(h.signals["spool_position"], np.arange(10) * 3e-6)
    assert set(h.signals) == {"current", "spool_position"}


def test_mapping_beats_recognition_and_override_beats_header_unit(tmp_path):
    p = write(tmp_path, "two.csv", "Time (s),Current (mA),Ch1 (V),P_A,position (mm)\n0,1,2,3,4\n1,2,3,4,5\n")
    t = read_table(p, columns={"current": "Ch1", "ram_position": "position"}, units={"Ch1": "mA", "P_A": "bar"})
    c = t.columns
    assert t.by_quantity("current").header == "Ch1 (V)"
    near(c["Ch1 (V)"].values, [2e-3, 3e-3])
    assert c["Current (mA)"].quantity is None and c["Current (mA)"].note == "a second current column ('Ch1 (V)' is used)"
    assert (c["P_A"].quantity, c["P_A"].unit) == ("pressure_A", "bar")
    near(c["P_A"].values, [3e5, 4e5])
    near(c["position (mm)"].values, [4e-3, 5e-3])
    assert c["position (mm)"].quantity == "ram_position"


def test_ambiguous_names_are_not_guessed(tmp_path):
    p = write(tmp_path, "amb.csv", "t (s),x (mm),position (mm),Pressure (bar),Command,Pressure A (bar)\n0,1,2,3,4,5\n1,1,2,3,4,5\n")
    c = read_table(p).columns
    for h in ("x (mm)", "position (mm)"):
        assert c[h].quantity is None and c[h].note == "ambiguous: spool_position or ram_position? name it with --column"
    assert c["Pressure (bar)"].note.startswith("ambiguous: pressure_A, pressure_B")
    assert c["Command"].note == "ambiguous: current or voltage? give its unit (A or V) or name it with --column"
    assert c["Pressure A (bar)"].quantity == "pressure_A"
    assert QUANTITIES["ram_position"][0] == "m"


@pytest.mark.parametrize("header, quantity, si", [
    ("Command (mA)", "current", "A"), ("Command (V)", "voltage", "V"), ("cmd [uA]", "current", "A"),
    ("Reference (mV)", "voltage", "V"), ("Amplitude (dB)", "magnitude", "dB"), ("Amplitude (mm/mA)", "magnitude", "m/A"),
    ("Amplitude (mV)", "amplitude", "V"), ("Gain (V/V)", "magnitude", "1"), ("Spool displacement (mils)", "spool_position", "m"),
    ("Actuator pos (in)", "ram_position", "m"), ("LVDT (V)", "lvdt_voltage", "V"), ("Oil temp (degC)", "temperature", "K"),
    ("Pressure A", "pressure_A", "Pa"), ("Current A", "current", "A"), ("ΔP (bar)", "load_pressure", "Pa"),
    ("P_A - P_B (bar)", "load_pressure", "Pa"), ("Flow rate (gal/min)", "flow", "m^3/s"), ("Q_leak (ccm)", "leakage", "m^3/s"),
])
def test_recognition_by_name_and_unit(tmp_path, header, quantity, si):
    units_ = {"Pressure A": "psi"} if header == "Pressure A" else None
    p = write(tmp_path, "one.csv", f"Time (s),{header}\n0,1\n")
    col = read_table(p, units=units_).columns[header]
    assert (col.quantity, col.si_unit) == (quantity, si)


def test_units_row_under_the_header(tmp_path):
    p = write(tmp_path, "catman.csv", "Time;Current;Flow;Comment\ns;[mA];L/min;\n0;1;2;a\n0,1;2;4;b\n")
    t = read_table(p)
    assert t.units_row == 2 and list(t.rows) == [3, 4]
    c = t.columns
    assert [x.unit for x in c.values()] == ["s", "mA", "L/min", "1"]
    near(c["Time"].values, [0.0, 0.1])
    near(c["Flow"].values, [2 * LPM, 4 * LPM])


def test_utf16_and_windows_1252_exports(tmp_path):
    p16 = write(tmp_path, "excel.txt", "Time (s)\tSpool (µm)\tTemp (°C)\n0\t1\t40\n1\t2\t41\n", encoding="utf-16")
    p1252 = write(tmp_path, "old.csv", "Time (s);Spool (µm);Temp (°C)\n0;1;40\n1;2;41\n", encoding="cp1252")
    for p in (p16, p1252):
        c = read_table(p).columns
        near(c["Spool (µm)"].values, [1e-6, 2e-6])
        near(c["Temp (°C)"].values, [313.15, 314.15])


def test_unused_columns_may_hold_text_or_unknown_units(tmp_path):
    p = write(tmp_path, "extra.csv", "Date (dd.mm.yyyy),Time (s),Current (mA),Operator,Valve S/N [-],Spare\n"
              + "".join(f"01.02.2024,{k},{k},J. Smith,SN-{k},\n" for k in range(10)))
    t = read_table(p)
    c = t.columns
    assert c["Date (dd.mm.yyyy)"].note == "unknown unit 'dd.mm.yyyy'; not used" and c["Date (dd.mm.yyyy)"].si_unit == "?"
    assert c["Operator"].quantity is None and c["Valve S/N [-]"].quantity is None
    (h,) = read_time_history(t.path)
    assert set(h.signals) == {"current"}
    near(h.signals["current"], np.arange(10) * 1e-3)


def test_blank_and_nan_cells_in_unused_columns_are_fine(tmp_path):
    p = write(tmp_path, "holes.csv", "Time (s),Current (mA),Ch7 (V)\n" + "".join(f"{k},{k},{'NaN' if k % 2 else ''}\n" for k in range(10)))
    (h,) = read_time_history(p)
    near(h.signals["current"], np.arange(10) * 1e-3)


def test_describe(tmp_path):
    p = write(tmp_path, "d.csv", "# c\nTime (ms),Current (mA),x (mm)\n0,1,2\n1,2,3\n\n2,3,4\n3,4,5\n")
    d = read_table(p).describe()
    assert d["delimiter"] == "comma" and d["header_row"] == 2 and d["data_rows"] == 4 and d["units_row"] is None
    assert d["segments"] == [{"label": "1", "rows": 2, "first_row": 3, "last_row": 4},
                             {"label": "2", "rows": 2, "first_row": 6, "last_row": 7}]
    assert d["columns"][0] == {"column": 1, "header": "Time (ms)", "quantity": "time", "unit": "ms", "si_unit": "s",
                               "min": 0.0, "max": 0.003, "plot": None, "resolution": [1e-3, 1e-3], "note": ""}
    assert d["columns"][2]["quantity"] is None and d["columns"][2]["min"] == pytest.approx(2e-3)
    # two runs of 2 rows: the columns suggest a time history, the reader refuses it, and so does describe()
    assert d["reads_as"] == [] and d["plots"] == []
    assert d["cannot_read_as"] == {"time history": f"{p}: rows 3-4, column 1 'Time (ms)': 2 points in segment '1'; "
                                                   "a time history needs at least 10"}
    json.dumps(d)


# ------------------------------------------------------------------ malformed files


TH = "Time (ms),Current (mA),Spool (mm)\n"


def th_rows(n=12, replace=None):
    rows = [[f"{k}", f"{k / 10:g}", f"{k / 100:g}"] for k in range(n)]
    for (r, c), v in (replace or {}).items():
        rows[r][c] = v
    return "".join(",".join(r) + "\n" for r in rows)


@pytest.mark.parametrize("name, text, read, message", [
    ("nan.csv", TH + th_rows(replace={(3, 1): "NaN"}), read_time_history,
     "row 5, column 2 'Current (mA)': no value ('NaN'); fill it in or remove the row"),
    ("blank.csv", TH + th_rows(replace={(4, 2): ""}), read_time_history,
     "row 6, column 3 'Spool (mm)': no value (blank cell); fill it in or remove the row"),
    ("short_row.csv", TH + "-1,1\n" + th_rows(), read_time_history,
     "row 2, column 3 'Spool (mm)': no value (blank cell); fill it in or remove the row"),
    ("backwards.csv", TH + th_rows(replace={(6, 0): "4"}), read_time_history,
     "row 8, column 1 'Time (ms)': time does not increase (0.004 s after 0.005 s); sort the rows, or separate the runs with a blank line"),
    ("few.csv", TH + th_rows(4), read_time_history,
     "rows 2-5, column 1 'Time (ms)': 4 points in segment '1'; a time history needs at least 10"),
    ("unknown.csv", "Time (ms),Current (furlong)\n0,1\n", read_table,
     "row 1, column 2 'Current (furlong)': unknown unit 'furlong' (in the header) for the current; fix the header or give "
     "--unit 'Current (furlong)=UNIT'"),
    ("wrong.csv", "Time (ms),current (V)\n0,1\n", read_table,
     "row 1, column 2 'current (V)': unit 'V' measures V, not current (A); fix the header, give --unit 'current (V)=UNIT', "
     "or say what the column is with --column 'QUANTITY=current (V)'"),
    ("nophase.csv", "Frequency (Hz),Magnitude (dB),Coherence\n1,0,1\n2,0,1\n3,0,1\n", read_frequency_response,
     "row 1: no phase column for a frequency response (columns: 'Frequency (Hz)' = frequency, 'Magnitude (dB)' = magnitude, "
     "'Coherence' = coherence); name it with --column phase=HEADER (columns={'phase': HEADER})"),
    ("text.csv", TH + th_rows(replace={(2, 1): "1.2.3"}), read_table, "row 4, column 2 'Current (mA)': '1.2.3' is not a number"),
    ("unit_in_cell.csv", TH + th_rows(replace={(2, 1): "5 mA"}), read_table, "row 4, column 2 'Current (mA)': '5 mA' is not a number"),
    ("dup.csv", "Time (ms),Flow (L/min),Current (mA),Flow (L/min)\n0,1,2,3\n", read_table,
     "row 1, columns 2 and 4: duplicate header 'Flow (L/min)'; rename one of them"),
    ("header_only.csv", "# nothing measured\nTime (ms),Current (mA)\n\n", read_table, "no data rows after the header (row 2)"),
    ("empty.csv", "# only a comment\n\n", read_table, "the file has no header and no data"),
    ("one_column.csv", "Time (ms)\n0\n1\n", read_table,
     "row 1: expected a header of two or more columns separated by comma, tab or semicolon, found 'Time (ms)'"),
    ("decimal_commas.csv", "Time (s),Current (mA)\n0,5,1,5\n", read_table,
     "row 2: 4 cells for 2 columns (the header at row 1) (if the numbers use decimal commas, separate the cells with "
     "semicolons or tabs)"),
    ("no_unit.csv", "Time,Current (mA)\n0,1\n", read_table,
     "row 1, column 1 'Time': the time has no unit; write it in the header, e.g. 'Time (ms)', or give --unit Time=UNIT"),
    ("mag_no_unit.csv", "f (Hz),Magnitude,Phase (deg)\n1,1,0\n", read_table,
     "row 1, column 2 'Magnitude': the magnitude has no unit: write 'dB', a ratio such as 'mm/mA', or '-' for a plain "
     "ratio in the header, or give --unit Magnitude=dB"),
    ("freq_back.csv", "f (Hz),Mag (dB),Phase (deg)\n1,0,0\n2,0,0\n3,0,0\n2.5,0,0\n", read_frequency_response,
     "row 5, column 1 'f (Hz)': frequency does not increase (2.5 Hz after 3 Hz); a sweep runs up or down; separate the "
     "sweeps with a blank line or a sweep column"),
    ("coh_pct.csv", "f (Hz),Mag (dB),Phase (deg),Coherence\n1,0,0,99\n2,0,0,98\n3,0,0,97\n", read_frequency_response,
     "row 2, column 4 'Coherence': coherence 99 is outside 0..1 (give --unit Coherence=% if it is in percent)"),
    ("neg_ratio.csv", "f (Hz),Gain (V/V),Phase (deg)\n1,1,0\n2,-0.5,0\n3,1,0\n", read_frequency_response,
     "row 3, column 2 'Gain (V/V)': magnitude -0.5; a magnitude ratio must be > 0 (give --unit 'Gain (V/V)=dB' if it is in dB)"),
    ("zero_hz.csv", "f (Hz),Mag (dB),Phase (deg)\n0,0,0\n2,0,0\n3,0,0\n", read_frequency_response,
     "row 2, column 1 'f (Hz)': frequency 0 Hz; it must be > 0"),
])
def test_malformed_files_give_file_row_and_column(tmp_path, name, text, read, message):
    p = write(tmp_path, name, text)
    before = sorted(tmp_path.iterdir())
    raises(read, f"{p}: {message}", path=p)
    assert sorted(tmp_path.iterdir()) == before  # nothing written


def test_bad_options(tmp_path):
    p = write(tmp_path, "daq.csv", "Ch1,Ch2\n0,1\n1,2\n")
    raises(read_table, f"{p}: row 1: no column 'Ch9' for --column current=Ch9; columns are ['Ch1', 'Ch2']",
           path=p, columns={"current": "Ch9"})
    raises(read_table, f"{p}: row 1: no column 'Ch 3' for --unit 'Ch 3=mA'; columns are ['Ch1', 'Ch2']", path=p, units={"Ch 3": "mA"})
    with pytest.raises(BenchDataError, match=r"^unknown quantity 'Ch1' in the column mapping \(write QUANTITY=COLUMN, e.g. current=Ch1\)"):
        read_table(p, columns={"Ch1": "current"})
    raises(read_table, f"{p}: row 1, column 1 'Ch1': unknown unit 'parsec' (given) for the time; give --unit Ch1=UNIT",
           path=p, columns={"time": "Ch1"}, units={"Ch1": "parsec"})
    raises(read_table, f"{p}: row 1, column 2 'Ch2': the current has no unit; write it in the header, e.g. 'Ch2 (mA)', or "
           "give --unit Ch2=UNIT", path=p, columns={"current": "Ch2"})
    with pytest.raises(BenchDataError, match="unknown quantity 'torque'"):
        read_static_curve(p, y="torque")
    raises(read_table, f"{tmp_path / 'missing.csv'}: cannot read (No such file or directory)", path=str(tmp_path / "missing.csv"))


def test_ragged_extra_cell_and_too_few_points_in_one_segment(tmp_path):
    p = write(tmp_path, "extra_cell.csv", "Time (s);Current (mA)\n0;1\n1;2;surplus\n")
    raises(read_table, f"{p}: row 3: 3 cells for 2 columns (the header at row 1)", path=p)
    p = write(tmp_path, "runt.csv", "Current (mA),Flow (L/min)\n1,1\n2,2\n3,3\n4,4\n5,5\n\n6,6\n")
    raises(read_static_curve, f"{p}: row 8, column 1 'Current (mA)': 1 point in segment '2'; a static curve needs at least 5", path=p)


# ------------------------------------------------------------------ unit spellings


@pytest.mark.parametrize("unit, si, factor", [
    ("GPM", "m^3/s", GPM), ("gpm", "m^3/s", GPM), ("Gpm", "m^3/s", GPM), ("gal/min", "m^3/s", GPM),
    ("psi", "Pa", PSI), ("psig", "Pa", PSI), ("PSIG", "Pa", PSI), ("PSI", "Pa", PSI), ("psid", "Pa", PSI), ("lbf/in2", "Pa", PSI),
    ("barg", "Pa", 1e5), ("Bar", "Pa", 1e5),
    ("in3/s", "m^3/s", IN3), ("in^3/s", "m^3/s", IN3), ("in³/s", "m^3/s", IN3), ("cu in/s", "m^3/s", IN3),
    ("cu. in./s", "m^3/s", IN3), ("cuin/s", "m^3/s", IN3), ("cis", "m^3/s", IN3), ("in3/sec", "m^3/s", IN3),
    ("in3/min", "m^3/s", IN3 / 60), ("ccm", "m^3/s", 1e-6 / 60), ("cc/min", "m^3/s", 1e-6 / 60), ("ml/min", "m^3/s", 1e-6 / 60),
    ("LPM", "m^3/s", LPM), ("Lpm", "m^3/s", LPM), ("lpm", "m^3/s", LPM), ("l/min", "m^3/s", LPM), ("L/min", "m^3/s", LPM),
    ("in", "m", INCH), ("inch", "m", INCH), ("inches", "m", INCH), ("in.", "m", INCH), ("mil", "m", 1e-3 * INCH),
    ("mils", "m", 1e-3 * INCH), ("thou", "m", 1e-3 * INCH), ("micron", "m", 1e-6), ("um", "m", 1e-6), ("µm", "m", 1e-6),
    ("μm", "m", 1e-6),
    ("mV", "V", 1e-3), ("uA", "A", 1e-6), ("µA", "A", 1e-6), ("μA", "A", 1e-6), ("mA", "A", 1e-3),
    ("msec", "s", 1e-3), ("sec", "s", 1.0), ("ms", "s", 1e-3), ("hz", "Hz", 1.0), ("kHz", "Hz", 1e3),
    ("°", "rad", DEG), ("deg", "rad", DEG), ("degrees", "rad", DEG), ("mm/mA", "m/A", 1.0), ("V/V", "1", 1.0), ("%", "1", 0.01),
    ("db", "dB", 1.0),
])
def test_unit_spellings_of_bench_exports(unit, si, factor):
    assert units.is_known(unit) and units.si_unit(unit) == si
    assert units.to_si(1.0, unit) == pytest.approx(factor, rel=1e-14)


@pytest.mark.parametrize("unit", ["°C", "degC", "deg C", "deg. C", "ºC", "℃", "C", "Celsius", "° C"])
def test_celsius_spellings(unit):
    assert units.si_unit(unit) == "K" and units.to_si(40.0, unit) == pytest.approx(313.15, rel=1e-15)


@pytest.mark.parametrize("unit", ["degF", "°F", "deg F", "℉", "F", "Fahrenheit"])
def test_fahrenheit_spellings(unit):
    assert units.to_si(212.0, unit) == pytest.approx(373.15, rel=1e-15)
    assert units.from_si(273.15, unit) == pytest.approx(32.0, abs=1e-12)


@pytest.mark.parametrize("unit", ["furlong", "mAmp", "psia", "cu/s", "dd.mm.yyyy"])
def test_unknown_units_stay_unknown(unit):
    assert not units.is_known(unit)


# ------------------------------------------------------------------ jaxsv inspect


CORPUS = ("Time (ms);Ch1;Spool pos (um);P_A psi;Remark\n0;1,5;25,1m;3k;ok\n1;2;26;3000;\n\n"
          "2;2,5;27;2,9k;x\n3;3;28;1k;\n")


def test_inspect_table(tmp_path, capsys):
    p = write(tmp_path, "bench.csv", CORPUS)
    assert cli.main(["inspect", p, "--unit", "Ch1=mA", "--column", "current=Ch1"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{p}: semicolon-separated, decimal commas, header at row 1, 4 data rows"
    assert out[2].split() == ["1", "Time", "(ms)", "time", "ms", "s", "0", "0.003"]
    assert out[3].split() == ["2", "Ch1", "current", "mA", "A", "0.0015", "0.003"]
    assert out[4].split()[:9] == ["3", "Spool", "pos", "(um)", "spool_position", "um", "m", "2.51e-08", "2.8e-05"]
    assert out[4].endswith("1 of 4 cells carry an SI prefix (e.g. '25,1m'), read as multiples of the header's um; "
                           "if they are in m, give --unit 'Spool pos (um)=m'")
    assert out[5].split() == ["4", "P_A", "psi", "pressure_A", "psi", "Pa", f"{1000 * PSI:.6g}", f"{3000 * PSI:.6g}"]
    assert out[6].split() == ["5", "Remark", "(not", "used)", "1", "1", "-", "-"]
    assert out[7] == "  2 segment(s): 1: rows 2-3 (2); 2: rows 5-6 (2)"
    assert out[8] == "  reads as: nothing (see below)"  # two runs of 2 rows: too short for the time-history reader
    assert out[9] == f"  cannot be read as time history: {p}: rows 2-3, column 1 'Time (ms)': 2 points in segment '1'; a time history needs at least 10"
    assert sorted(tmp_path.iterdir()) == [tmp_path / "bench.csv"]


def test_inspect_json_matches_describe(tmp_path, capsys):
    p = write(tmp_path, "bench.csv", CORPUS)
    assert cli.main(["inspect", p, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d == read_table(p).describe()
    assert [c["quantity"] for c in d["columns"]] == ["time", None, "spool_position", "pressure_A", None]
    assert cli.main(["inspect", p, "--json", "--unit", "Ch1=uA", "--column", "voltage=Spool pos (um)",
                     "--unit", "Spool pos (um)=mV"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d == read_table(p, units={"Ch1": "uA", "Spool pos (um)": "mV"}, columns={"voltage": "Spool pos (um)"}).describe()
    ch1, spool = d["columns"][1], d["columns"][2]
    assert (ch1["quantity"], ch1["unit"], ch1["si_unit"]) == (None, "uA", "A")
    assert ch1["min"] == pytest.approx(1.5e-6, rel=1e-15) and ch1["max"] == pytest.approx(3e-6, rel=1e-15)
    assert (spool["quantity"], spool["unit"], spool["si_unit"], spool["max"]) == ("voltage", "mV", "V", pytest.approx(0.028))


@pytest.mark.parametrize("text, args, message", [
    ("Time (ms),current (V)\n0,1\n", [], "row 1, column 2 'current (V)': unit 'V' measures V, not current (A)"),
    ("Time (ms),Current (mA),Current (mA)\n0,1,2\n", [], "row 1, columns 2 and 3: duplicate header 'Current (mA)'"),
    ("Time (ms),Current (mA)\n", [], "no data rows after the header (row 1)"),
    ("Time (ms),Current (mA)\n0,abc\n", [], "row 2, column 2 'Current (mA)': 'abc' is not a number"),
    ("Time (ms),Ch1\n0,1\n", ["--column", "current=Ch1"], "row 1, column 2 'Ch1': the current has no unit"),
    ("Time (ms),Ch1\n0,1\n", ["--unit", "Ch1"], "--unit 'Ch1': write COLUMN=UNIT"),
    ("Time (ms),Ch1\n0,1\n", ["--unit", "Ch2=mA"], "row 1: no column 'Ch2' for --unit Ch2=mA"),
])
def test_inspect_errors_are_one_line_exit_2_nothing_written(tmp_path, capsys, text, args, message):
    p = write(tmp_path, "bad.csv", text)
    assert cli.main(["inspect", p, *args]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("jaxsv: error: ") and message in err and "\n" not in err
    assert captured.out == ""
    assert sorted(tmp_path.iterdir()) == [tmp_path / "bad.csv"]


def test_one_current_column_per_coil_drives_each_coil(tmp_path):
    """A four-coil valve's record with one current column per coil (several spellings): each
    column is that coil's quantity, drives its channel, and the bench's default system
    channels are found without naming them (issue #12: readers for multi-coil valves)."""
    from identification.experiments import TimeDomain
    from jaxsv.systems import OpenLoop, PressureLoad
    from jaxsv.valves.ddv import DirectDriveValve

    rows = "\n".join(f"{k * 1e-3:g},{k},{2 * k},{3 * k},{4 * k},{0.01 * k}" for k in range(12))
    path = write(tmp_path, "coils.csv", f"time (s),I1 (mA),current_2 (mA),Coil 3 current (mA),coil4 i (mA),spool (mm)\n{rows}\n")
    (h,) = read_time_history(path)
    for k in range(1, 5):
        near(h.signals[f"current_{k}"], 1e-3 * k * np.arange(12))
    valve = DirectDriveValve()
    exp = TimeDomain.from_history(OpenLoop(valve, PressureLoad(valve.port_pairs)), h, noise={"spool_position": 1e-6})
    assert sorted(exp.inputs) == [f"current_{k}" for k in range(1, 5)]
    near(exp.inputs["current_3"](np.asarray(5e-3)), 15e-3)
    assert list(exp.measured) == ["x_v"]
