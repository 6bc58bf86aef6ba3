"""Logs: CSV and .mat round trips in every layout, unit mapping, real files, bad input."""

import dataclasses

import numpy as np
import pytest
import scipy.io

from lfjc_opt import Log, LogError, synthesize
from lfjc_opt.errors import OptionError
from lfjc_opt.io.matlog import MAT_LAYOUTS, load_mat, save_mat
from lfjc_opt.rig.parameters import ENCODER_RESOLUTION


@pytest.fixture(scope="module")
def log():
    return synthesize("chirp", duration=0.5, seed=3)


def test_synthetic_log_is_quantised_and_noisy(log):
    counts = log.x2 / ENCODER_RESOLUTION
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert log.signals == ("xc", "x2") and log.Ts == pytest.approx(1e-3)


def test_csv_round_trip(log, tmp_path):
    path = tmp_path / "run.csv"
    log.to_csv(path)
    assert path.read_text().splitlines()[:3] == ["# input: voltage", "# chirp ±3 V, 0.2–10 Hz; 0.5 s at 1000 Hz",
                                                 "t,vm,xc,x2"]
    back = Log.from_csv(path)
    assert back.description == log.description and back.input == log.input == "voltage"
    np.testing.assert_array_equal(back.t, log.t)  # the sample clock's times, exactly
    for name in log.columns:
        np.testing.assert_allclose(getattr(back, name), getattr(log, name), rtol=1e-8, atol=0)
    counts = back.x2 / ENCODER_RESOLUTION  # the encoders' counts survive
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)


def test_csv_writes_the_precision_the_data_has(log, tmp_path):
    flipped = dataclasses.replace(log, xc=-log.xc, x2=-log.x2)  # encoder zeros become -0.0
    assert np.any(np.signbit(flipped.xc) & (flipped.xc == 0))
    flipped.to_csv(tmp_path / "run.csv")
    cells = [c for row in (tmp_path / "run.csv").read_text().splitlines()[2:] for c in row.split(",")]
    assert "-0" not in cells and "0" in cells
    assert max(len(c.lstrip("-").split("e")[0].replace(".", "").lstrip("0")) for c in cells) <= 9
    assert {"0.001", "0.002", "-2.27485e-05"} <= set(cells)  # time to the clock, positions to the count


def test_csv_with_velocities_round_trip(tmp_path):
    t = np.arange(5) * 0.01
    full = Log(t=t, vm=t, xc=t, x2=-t, dxc=np.ones(5), dx2=2 * np.ones(5))
    full.to_csv(tmp_path / "v.csv")
    assert (tmp_path / "v.csv").read_text().splitlines()[0] == "t,vm,xc,x2,dxc,dx2"
    np.testing.assert_array_equal(Log.from_csv(tmp_path / "v.csv").states(), full.states())


def test_csv_mapped_columns_and_units(tmp_path):
    (tmp_path / "lab.csv").write_text("time,volts,cart,load\n0,1,1000,10\n0.001,2,2000,20\n0.002,3,3000,30\n")
    log = Log.from_csv(tmp_path / "lab.csv", columns={"t": "time", "vm": "volts", "xc": "cart", "x2": "load"},
                       units={"xc": "mm", "x2": "counts"})
    np.testing.assert_allclose(log.xc, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(log.x2, np.array([10, 20, 30]) * ENCODER_RESOLUTION)


@pytest.mark.parametrize("layout", MAT_LAYOUTS)
def test_mat_round_trip(log, tmp_path, layout):
    save_mat(log, tmp_path / "run.mat", layout)
    back = load_mat(tmp_path / "run.mat")
    for name in log.columns:
        np.testing.assert_allclose(getattr(back, name), getattr(log, name), rtol=0, atol=0)


def test_mat_multi_signal_selectors(log, tmp_path):
    quarc = np.vstack([log.t, log.vm, log.xc, log.x2])
    scipy.io.savemat(tmp_path / "q.mat", {"data": quarc})
    back = load_mat(tmp_path / "q.mat", columns={"vm": "data:1", "xc": "data:2", "x2": "data:3"})
    np.testing.assert_array_equal(back.x2, log.x2)
    with pytest.raises(LogError, match="holds 3"):
        load_mat(tmp_path / "q.mat", columns={"vm": "data:1", "xc": "data:4"})


def test_real_vectors_file(real_data):
    log = load_mat(real_data / "2-1" / "2_1.mat", columns={"vm": "u", "xc": "x1", "x2": "x2"},
                   units={"xc": "mm", "x2": "mm"})
    assert log.n == 4001 and log.Ts == pytest.approx(1e-3)
    assert 0.005 < np.ptp(log.x2) < 0.1  # tens of millimetres, now in metres


def test_real_structure_with_time_file(real_data):
    log = load_mat(real_data / "2-3" / "2_3_0-270.mat",
                   columns={"vm": "ScopeData_u", "xc": "ScopeData_x1", "x2": "ScopeData_x2"}, units={"xc": "mm", "x2": "mm"})
    assert log.n == 4001 and log.t[-1] == pytest.approx(4.0)


def test_real_velocity_only_file(real_data):
    log = load_mat(real_data / "2-5" / "1_0V" / "2-5a.mat", columns={"vm": "u", "dxc": "v1", "dx2": "v2"},
                   units={"dxc": "mm/s", "dx2": "mm/s"})
    assert log.signals == ("dxc", "dx2") and set(np.unique(log.vm)) == {-1.0, 1.0}


def test_missing_variable_lists_what_the_file_has(real_data):
    with pytest.raises(LogError, match=r"no variable 'volts'.*u, v1, v1_filt"):
        load_mat(real_data / "2-6" / "2_6-1_0Hz.mat", columns={"vm": "volts", "dxc": "v1"})


@pytest.mark.parametrize("kwargs, message", [
    (dict(t=[0, 1, 2], vm=[0, 0, 0], xc=[0, np.nan, 0]), "NaN"),
    (dict(t=[0, 1, 2], vm=[0, 0, 0], xc=[0, np.inf, 0]), "NaN/inf"),
    (dict(t=[0, 2, 1], vm=[0, 0, 0], xc=[0, 0, 0]), "time must increase"),
    (dict(t=[0, 1, 2, 4], vm=[0] * 4, xc=[0] * 4), "not uniformly sampled"),
    (dict(t=[0, 1, 2], vm=[0, 0], xc=[0, 0, 0]), "different lengths"),
    (dict(t=[0, 1, 2], vm=[0, 0, 0]), "at least one of"),
])
def test_bad_logs(kwargs, message):
    with pytest.raises(LogError, match=message):
        Log(**kwargs)


def test_bad_units_and_files(tmp_path):
    (tmp_path / "a.csv").write_text("t,vm,xc,x2\n0,0,0,0\n0.1,0,0,0\n")
    with pytest.raises(LogError, match="unknown unit 'furlong'"):
        Log.from_csv(tmp_path / "a.csv", units={"xc": "furlong"})
    with pytest.raises(LogError, match="no column 'pos'"):
        Log.from_csv(tmp_path / "a.csv", columns={"xc": "pos"})
    (tmp_path / "b.mat").write_bytes(b"not a mat file at all")
    with pytest.raises(LogError, match="not a readable .mat"):
        load_mat(tmp_path / "b.mat")
    with pytest.raises(LogError, match="no such .mat"):
        load_mat(tmp_path / "missing.mat")


def test_read_log_dispatches_on_suffix(log, tmp_path):
    from lfjc_opt.io.readers import read_log
    log.to_csv(tmp_path / "a.csv")
    save_mat(log, tmp_path / "a.mat", "structure")
    np.testing.assert_allclose(read_log(tmp_path / "a.csv").x2, log.x2, rtol=1e-8, atol=0)  # to CSV_DIGITS
    np.testing.assert_array_equal(read_log(tmp_path / "a.mat").x2, log.x2)  # binary: exact
    with pytest.raises(LogError, match="unknown log format '.txt'"):
        read_log(tmp_path / "a.txt")


def test_cli_log_mapping_options(tmp_path):
    import argparse

    from lfjc_opt.cli.log_options import read_logs
    (tmp_path / "lab.csv").write_text("time,volts,cart,load\n0,1,1,10\n0.001,2,2,20\n0.002,3,3,30\n")
    args = argparse.Namespace(columns="t=time,vm=volts,xc=cart,x2=load", units="xc=mm,x2=mm")
    (log,) = read_logs([str(tmp_path / "lab.csv")], args)
    np.testing.assert_allclose(log.x2, [0.01, 0.02, 0.03])
    with pytest.raises(OptionError, match="--columns takes name=value items"):
        read_logs([str(tmp_path / "lab.csv")], argparse.Namespace(columns="t:time", units=None))


def test_plot_titles_and_no_flat_voltage_panel():
    import matplotlib.pyplot as plt

    from lfjc_opt.plotting import plot_log

    free = plot_log(synthesize("free-oscillation", duration=0.3))
    assert len(free.axes) == 1 and free.axes[0].get_ylabel() == "position (mm)"
    assert free.axes[0].get_title() == "free oscillation from x2 = 0.01 m, IP02 cart clamped; 0.3 s at 1000 Hz"
    driven = plot_log(synthesize("chirp", duration=0.3, signal_options={"f0": 1.0, "f1": 5.0}))
    assert [ax.get_ylabel() for ax in driven.axes] == ["position (mm)", "motor voltage Vm (V)"]
    assert driven.axes[0].get_title() == "chirp ±3 V, 1–5 Hz; 0.3 s at 1000 Hz"
    plt.close("all")


def test_log_repr_is_short(log):
    assert repr(log) == "<Log 'chirp': 501 samples at 1000 Hz over 0.5 s, columns t, vm, xc, x2; chirp ±3 V, 0.2–10 Hz; 0.5 s at 1000 Hz>"
