"""Malformed log and rig files: each a clear LogError/ParameterError that says what and where."""

import json

import numpy as np
import pytest
import scipy.io

from lfjc_opt import Log, LogError, ParameterError, Parameters, read_log, synthesize, write_log
from lfjc_opt.model.integrate import MAX_SUBSTEPS, substeps_for
from lfjc_opt.plotting import plot_log

GOOD = "t,vm,xc\n0,0,0\n0.001,0,0\n0.002,0,0\n"


@pytest.mark.parametrize("content, message", [
    (b"", r"is empty: it needs a header row"),
    (b"t,vm,xc\n", r"has a header \(t, vm, xc\) but no data rows"),
    (b"\x89PNG\r\n\x1a\n\xff\xfe", r"is not UTF-8 text \(byte 0: b'\\x89'\); is it a binary file"),
    (b"t,vm,xc\n0,0\x00,0\n", r"holds NUL bytes \(line 2\)"),
    (b"t,vm,xc,xc\n0,0,0,0\n0.001,0,0,0\n", r"duplicate column\(s\) xc"),
    (b"t,vm,xc\n0,0,0\n0.001,abc,0\n", r"line 3, column 'vm': 'abc' is not a number"),
    (b"t,vm,xc\n0,0,0\n0.001,0,0,5\n", r"line 3: 4 cells, but the header has 3"),
    (b"t,vm,xc\n0,0,0\n1,0,0\n2,0,0\n", r"1 s is implausibly long .* is the time in ms\? .*--units t=ms"),
    (b"t,vm,xc\n0,0,0\n1e-7,0,0\n2e-7,0,0\n", r"implausibly short"),
])
def test_bad_csv(tmp_path, content, message):
    (tmp_path / "bad.csv").write_bytes(content)
    with pytest.raises(LogError, match=message):
        read_log(tmp_path / "bad.csv")


def test_bom_and_comments_are_read(tmp_path):
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    assert read_log(tmp_path / "bom.csv").columns == ("t", "vm", "xc")
    (tmp_path / "c.csv").write_text("# a run\n# second line\n" + GOOD)
    assert read_log(tmp_path / "c.csv").description == "a run\nsecond line"


def test_time_in_ms_reads_with_units(tmp_path):
    (tmp_path / "ms.csv").write_text("t,vm,xc\n0,0,0\n1,0,0\n2,0,0\n")
    assert read_log(tmp_path / "ms.csv", units={"t": "ms"}).Ts == pytest.approx(1e-3)


def test_column_key_not_ours(tmp_path):
    (tmp_path / "a.csv").write_text(GOOD)
    with pytest.raises(LogError, match=r"unknown column name\(s\) \['X2'\] to map; ours are t, vm, xc, x2"):
        read_log(tmp_path / "a.csv", columns={"X2": "pos2"})
    scipy.io.savemat(tmp_path / "a.mat", {"t": np.arange(3) * 1e-3, "vm": np.zeros(3), "xc": np.zeros(3)})
    with pytest.raises(LogError, match=r"unknown column name\(s\) \['X2'\]"):
        read_log(tmp_path / "a.mat", columns={"X2": "pos2"})


def test_mat_string_variable_and_scope_without_values(tmp_path):
    scipy.io.savemat(tmp_path / "s.mat", {"vm": "hello", "xc": np.zeros(3), "t": np.arange(3) * 1e-3})
    with pytest.raises(LogError, match="variable 'vm' in s.mat holds text, not numbers; .*--columns"):
        read_log(tmp_path / "s.mat")
    scipy.io.savemat(tmp_path / "st.mat", {"vm": {"time": np.arange(3) * 1e-3, "signals": {"dimensions": 1}},
                                           "xc": np.zeros(3)})
    with pytest.raises(LogError, match=r"scope structure 'vm' in st.mat has no signals.values field"):
        read_log(tmp_path / "st.mat")
    (tmp_path / "junk.mat").write_bytes(b"\x00\x01junk" * 40)
    with pytest.raises(LogError, match="not a readable .mat file"):
        read_log(tmp_path / "junk.mat")


def test_mat_sparse_quarc_time_and_rows_of_signals(tmp_path):
    import scipy.sparse

    t = np.arange(1001) * 1e-3
    u, x = np.sign(np.sin(7 * t)), 1e-3 * np.cos(3 * t)
    # a sparse variable (MATLAB's sparse()) holds the same numbers
    scipy.io.savemat(tmp_path / "sp.mat", {"t": t[:, None], "vm": scipy.sparse.csc_matrix(u[:, None]), "x2": x[:, None]})
    log = read_log(tmp_path / "sp.mat")
    assert np.array_equal(log.vm, u) and np.array_equal(log.x2, x)
    # t mapped to a value row of a QUARC matrix, whose time is its row 0
    scipy.io.savemat(tmp_path / "q.mat", {"data": np.vstack([t, u, x])})
    with pytest.raises(LogError, match=r"t=data:1 names a signal of 'data' .* carries its own time .* leave t unmapped"):
        read_log(tmp_path / "q.mat", columns={"t": "data:1", "vm": "data:1", "x2": "data:2"})
    assert read_log(tmp_path / "q.mat", columns={"vm": "data:1", "x2": "data:2"}).n == t.size
    # a 3 x N vm: read as a QUARC matrix its row 0 would be time, which it is not
    scipy.io.savemat(tmp_path / "r.mat", {"t": t[:, None], "vm": np.vstack([u, u, u]), "x2": x[:, None]})
    with pytest.raises(LogError, match=r"variable 'vm' in r.mat has shape \(3, 1001\): read as a QUARC matrix, its "
                                       r"row 0 is the time, but time must increase.*store each as a vector"):
        read_log(tmp_path / "r.mat")


def test_mat_round_trip_keeps_the_description(tmp_path):
    log = synthesize("prbs", duration=0.2, signal_options={"hold": 0.02})
    write_log(log, tmp_path / "p.mat")
    assert read_log(tmp_path / "p.mat").description == log.description == "PRBS ±3 V, hold 0.02 s; 0.2 s at 1000 Hz"


def test_real_mat_listing_has_no_stray_none_and_a_hint(real_data):
    with pytest.raises(LogError) as info:
        read_log(real_data / "2-1" / "2_1.mat")
    text = str(info.value)
    assert "has no variable 'vm'; it has: ScopeData_u," in text and "None" not in text
    assert "--columns vm=" in text


@pytest.mark.parametrize("data, message", [
    ({"Ks": "160"}, r"Ks must be a number, got '160' \(str\)"),
    ({"Ks": True}, r"Ks must be a number, got True \(bool\)"),
    ({"n_extra_weights_LFJ": "two"}, r"n_extra_weights_LFJ must be a number, got 'two'"),
    ({"n_extra_weights_LFJ": 1.5}, r"n_extra_weights_LFJ must be a non-negative integer"),
    ({"Ks": 1e300}, r"Ks must be positive, within \(0, 100000\] N/m, got 1e\+300"),
    ({"Rm": 2600.0}, r"Rm must be positive, within \(0, 100\] ohm"),
    ({"Mc_offset": 80.0}, r"Mc_offset must be in range, within \[-50, 50\] kg"),
    ({"x_safe": 0.5}, r"x_safe .* must lie within half the travel"),
    ({"Mc": 0.31}, r"unknown parameter\(s\) \['Mc'\]; Mc is derived .* Mc_offset"),
    ({"units": {"Ks": "N/mm"}}, r"'units' gives Ks as 'N/mm', but its unit is 'N/m'"),
])
def test_bad_rig_json(tmp_path, data, message):
    (tmp_path / "rig.json").write_text(json.dumps(data))
    with pytest.raises(ParameterError, match=message):
        Parameters.load(tmp_path / "rig.json")


def test_checked_values_are_stored():
    p = Parameters(Ks=np.float32(150.0), n_extra_weights_LFJ=np.int64(1), M_extra_weight_LFJ=0.1)
    assert type(p.Ks) is float and type(p.n_extra_weights_LFJ) is int and p.Ks == 150.0


def test_binary_rig_json(tmp_path):
    (tmp_path / "rig.json").write_bytes(b'{"Ks": \xff\xfe}')
    with pytest.raises(ParameterError, match="is not UTF-8 text"):
        Parameters.load(tmp_path / "rig.json")


def test_substeps_are_capped():
    stiff = Parameters(Ks=1e5, M_cart_LFJ=0.01, M_spring_connecting_piece=0.0)
    assert substeps_for(1e-3, stiff) < MAX_SUBSTEPS
    with pytest.raises(ParameterError, match=r"would need .* RK4 substeps \(at most 1000\) for the spring rate"):
        substeps_for(0.5, stiff)


def test_trim():
    log = synthesize("step", duration=0.5)
    part = log.trim(0.1, 0.2)
    assert part.t[0] == pytest.approx(0.1) and part.t[-1] == pytest.approx(0.2) and part.n == 101
    assert log.trim(stop=0.05).n == 51 and log.trim(start=0.45).n == 51
    for start, stop, message in ((0.3, 0.2, "must come before"), (2.0, None, "lies outside"),
                                 (float("nan"), None, "start must be finite")):
        with pytest.raises(LogError, match=message):
            log.trim(start, stop)


def test_log_with_velocities_only_plots():
    import matplotlib.pyplot as plt

    t = np.arange(50) * 1e-3
    fig = plot_log(Log(t=t, vm=np.sin(t), dxc=np.cos(t)))
    assert [ax.get_ylabel() for ax in fig.axes] == ["velocity (mm/s)", "motor voltage Vm (V)"]
    plt.close(fig)


@pytest.mark.parametrize("options, message", [
    (dict(duration=1e9), r"asks for 1e\+12 samples; at most 1e\+07"),
    (dict(rate=1e9), r"rate must be within \[1, 100000\] Hz"),
    (dict(x2_0=10.0), r"x2_0 = 10 m is off the track"),
    (dict(kind="prbs", signal_options={"f0": 1.0}), r"the prbs input has no setting f0; its settings: hold, seed"),
])
def test_synthesize_checks_sizes_before_allocating(options, message):
    with pytest.raises(ParameterError, match=message):
        synthesize(**options)


def test_every_field_has_a_range_and_a_unit_and_the_handout_rig_is_inside():
    from dataclasses import fields

    from lfjc_opt.rig.parameters import RANGES, UNITS

    names = {f.name for f in fields(Parameters)} - {"friction_law"}  # a name, not a number
    assert set(RANGES) == names and set(UNITS) == names
    for name, (low, high, _) in RANGES.items():
        value = getattr(Parameters.handout(), name)
        assert low <= value <= high or (name.endswith(("_min", "_max")) and abs(value) == float("inf"))  # no stop
        with pytest.raises(ParameterError, match=name):  # above its range, or below one without a top
            Parameters(**{name: high * 2 + 1 if high < float("inf") else low - 1})


def test_shared_validators():
    from lfjc_opt.checks import require_count, require_in_range, require_sample_time

    assert require_count("N", np.int64(50), 1, 1000) == 50 and require_count("N", 5.0, 1, 10) == 5
    for value, message in ((5000, r"N must be an integer within \[1, 1000\], got 5000"), (2.5, "must be an integer"),
                           (True, "must be an integer")):
        with pytest.raises(ParameterError, match=message):
            require_count("N", value, 1, 1000)
    assert require_in_range("x", 0.5, 0.0, 1.0) == 0.5
    with pytest.raises(ParameterError, match=r"x must be within \[0, 1\] m, got 2.0"):
        require_in_range("x", 2.0, 0.0, 1.0, unit="m")
    with pytest.raises(ParameterError, match="x must be finite"):
        require_in_range("x", float("nan"), 0.0, 1.0)
    assert require_sample_time(1e-3) == 1e-3
    with pytest.raises(ParameterError, match="is the time in ms"):
        require_sample_time(1.0)
