"""Logs as objects (MATLAB's iddata): detrend, filter, decimate, resample, merge, plot, and
``lfjc-opt plot``; each against a closed form or an independent computation."""

import dataclasses
import warnings
from collections.abc import Sequence

import numpy as np
import pytest

from estimation import fit
from lfjc_opt import LfjcWarning, Log, LogError, Logs, Parameters, merge, synthesize
from lfjc_opt.cli.main import main
from lfjc_opt.io.operations import held_mean
from lfjc_opt.simulation.plant import simulate_states

P = Parameters.handout()


@pytest.fixture(scope="module")
def chirp():
    return synthesize("chirp", P, duration=4.0, amplitude=3.0, seed=4, signal_options={"f0": 0.5, "f1": 8.0})


def _log(t, **signals):
    return Log(t=t, vm=signals.pop("vm", np.zeros(t.size)), name="made", **signals)


def test_detrend_removes_a_line_exactly_and_leaves_the_input():
    t = np.arange(2000) * 1e-3
    wave = 0.01 * np.sin(2 * np.pi * 3.0 * t)
    log = _log(t, vm=1.0 + 0.5 * t, xc=0.2 + 0.03 * t + wave, x2=0.1 + wave)
    flat = log.detrend("linear")
    line = np.polyval(np.polyfit(t, wave, 1), t)              # the wave's own least-squares line
    np.testing.assert_allclose(flat.xc, wave - line, atol=1e-12)
    np.testing.assert_array_equal(flat.vm, log.vm)
    assert flat.description.endswith("detrended (linear): xc, x2")
    both = log.detrend("mean", input=True)
    assert abs(both.vm.mean()) < 1e-12 and abs(both.x2.mean()) < 1e-12
    np.testing.assert_allclose(both.x2 - both.xc, log.x2 - log.xc - np.mean(log.x2 - log.xc), atol=1e-12)
    only = log.detrend(signals=("x2",))
    np.testing.assert_array_equal(only.xc, log.xc)


def test_detrend_and_filter_refuse_what_the_log_lacks():
    log = _log(np.arange(100) * 1e-3, x2=np.zeros(100))
    with pytest.raises(LogError, match="unknown detrend kind 'quadratic'; valid: mean, linear"):
        log.detrend("quadratic")
    with pytest.raises(LogError, match="has no signal 'xc'; it has x2"):
        log.detrend(signals=("xc",))
    with pytest.raises(LogError, match="cutoff 600 Hz must be below the Nyquist frequency .* 500 Hz"):
        log.filter(600.0)
    with pytest.raises(LogError, match="needs more than"):
        _log(np.arange(12) * 1e-3, x2=np.zeros(12)).filter(10.0)
    with pytest.raises(LogError, match="order must be an integer within"):
        log.filter(10.0, order=0)


def test_filter_is_zero_phase_and_removes_what_lies_above_its_cutoff():
    t = np.arange(4000) * 1e-3
    slow = 0.01 * np.sin(2 * np.pi * 1.0 * t)
    log = _log(t, x2=slow + 0.002 * np.sin(2 * np.pi * 120.0 * t))
    out = log.filter(10.0).x2
    middle = slice(500, 3500)                                 # away from the edges' transients
    # A 4th-order Butterworth at 10 Hz, run twice: |H(1 Hz)|² = 1 / (1 + 0.1⁸), no phase.
    np.testing.assert_allclose(out[middle], slow[middle] / (1 + 0.1**8), atol=2e-6)
    assert np.max(np.abs(out[middle] - slow[middle])) < 1e-3 * 0.002 * 120


def test_held_mean_keeps_the_integral_and_repeats_values_on_a_finer_grid():
    rng = np.random.default_rng(0)
    t = np.arange(50) * 0.01
    u = rng.normal(size=50)
    coarse = held_mean(t, u, t[::5], 0.05)
    np.testing.assert_allclose(coarse, u.reshape(10, 5).mean(axis=1), atol=1e-12)
    fine = held_mean(t, u, np.arange(100) * 0.005, 0.005)
    np.testing.assert_allclose(fine, np.repeat(u, 2), atol=1e-12)
    odd = np.arange(17) * 0.03                                   # straddles the switches; ends at 0.51 s
    exact = np.sum(u) * 0.01 + u[-1] * (0.51 - 0.50)             # the last value held past the last sample
    assert np.sum(held_mean(t, u, odd, 0.03)) * 0.03 == pytest.approx(exact, abs=1e-12)


def test_decimate_keeps_a_held_input_whole_and_the_model_consistent(chirp):
    prbs = synthesize("prbs", P, duration=2.0, seed=1, signal_options={"hold": 0.02})
    coarse = prbs.decimate(10)
    assert coarse.n == 201 and coarse.Ts == pytest.approx(0.01)
    np.testing.assert_allclose(coarse.vm, prbs.vm[::10], atol=1e-12)    # held over whole blocks: unchanged
    # The averaged input drives the model along the decimated positions; the input's samples
    # alone (what a naive [::q] keeps) leave it half a coarse sample behind.
    dec = chirp.decimate(10)
    x_mean = simulate_states(P, dec.t, dec.vm)
    x_pick = simulate_states(P, dec.t, chirp.vm[::10])
    err_mean, err_pick = (np.sqrt(np.mean((x[:, 1] - dec.x2) ** 2)) for x in (x_mean, x_pick))
    assert err_mean < 2e-4 and err_mean < 0.2 * err_pick
    assert "input averaged over each 10 samples" in dec.description
    with pytest.raises(LogError, match="factor must be an integer within"):
        chirp.decimate(0)
    assert chirp.decimate(1) is chirp


def test_a_fit_on_the_decimated_log_finds_the_rig():
    truth = Parameters(Ks=180.0, Beq1=6.0)
    log = synthesize("chirp", truth, duration=6.0, amplitude=3.0, seed=2, signal_options={"f0": 0.5, "f1": 6.0})
    result = fit(log.decimate(5), P, free=("Ks", "Beq1", "Beq2"))
    assert result.usable
    assert result.estimates["Ks"] == pytest.approx(180.0, rel=2e-3)
    assert result.estimates["Beq1"] == pytest.approx(6.0, rel=5e-3)


def test_resample_agrees_with_decimate_on_a_multiple_and_regularises_a_jittery_clock(chirp):
    np.testing.assert_allclose(chirp.resample(0.005).x2, chirp.decimate(5).x2, atol=1e-9)
    up = chirp.resample(5e-4)
    np.testing.assert_allclose(up.vm[: 2 * (chirp.n - 1)], np.repeat(chirp.vm[:-1], 2), atol=1e-12)
    rng = np.random.default_rng(1)
    t = np.arange(1000) * 1e-3 + rng.uniform(-2e-5, 2e-5, 1000)
    log = _log(t, x2=np.sin(2 * np.pi * t))
    even = log.resample(2e-3)
    np.testing.assert_allclose(np.diff(even.t), 2e-3, rtol=1e-9)
    np.testing.assert_allclose(even.x2, np.sin(2 * np.pi * even.t), atol=2e-4)
    with pytest.raises(LogError, match="leaves fewer than 2 samples"):
        _log(np.arange(100) * 1e-3, x2=np.zeros(100)).resample(0.5)


def test_a_new_grid_is_checked_as_the_request_it_is(chirp):
    """A sample time outside the rig's range is blamed on the request, not on the file's time
    unit; a grid too fine for memory and a cut-off too low to compute are refused by name."""
    for call, request in ((lambda: chirp.resample(2.0), "resample to Ts = 2 s"),
                          (lambda: chirp.resample(1e-8), "resample to Ts = 1e-08 s"),
                          (lambda: chirp.decimate(1000), "decimate by 1000")):
        with pytest.raises(LogError, match=f"^{request} of log 'chirp' .* asks for a sample time of") as caught:
            call()
        assert "is the time in" not in str(caught.value)
    t = np.arange(200_001) * 1e-3
    with pytest.raises(LogError, match=r"resample to Ts = 1e-05 s would give log 'made' \(200 s long\) 20000001 "
                                       r"samples, over the 10000000"):
        _log(t, x2=np.zeros(t.size)).resample(1e-5)
    with pytest.raises(LogError, match=r"filter on log 'chirp': a low-pass at 1e-09 Hz is below 1e-05 of the Nyquist "
                                       r"frequency \(500 Hz\).*at least 0.005 Hz"):
        chirp.filter(1e-9)
    slow = chirp.filter(0.005)  # the lowest: computed, and a low-pass (the mean through, the wave out)
    assert np.all(np.isfinite(slow.x2)) and np.ptp(slow.x2) < 0.1 * np.ptp(chirp.x2)


def test_plot_names_the_option_whose_request_is_refused(chirp, tmp_path, capsys):
    chirp.to_csv(tmp_path / "c.csv")
    for option, value, message in (("--resample", "1e-9", "--resample 1e-09: resample to Ts = 1e-09 s"),
                                   ("--lowpass", "1e-9", "--lowpass 1e-09: filter on log 'c': a low-pass at 1e-09 Hz"),
                                   ("--decimate", "2000", "--decimate 2000: decimate by 2000 of log 'c'")):
        assert main(["plot", str(tmp_path / "c.csv"), option, value, "--out", str(tmp_path / "c.png")]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"lfjc-opt: error: {message}") and "Traceback" not in err, err


def test_merge_makes_the_multi_experiment_set_fit_takes(chirp):
    other = synthesize("prbs", P, duration=2.0, seed=5)
    logs = chirp.merge(other)
    assert isinstance(logs, Sequence) and len(logs) == 2 and logs[1] is other
    assert merge(logs, chirp).names == ("chirp", "prbs", "chirp")      # a Logs is flattened
    assert isinstance(logs[:1], Logs) and logs.signals == ("xc", "x2")
    assert len(logs.decimate(2)[0].t) == (chirp.n + 1) // 2
    a = fit(logs, P, free=("Ks", "Beq1"))
    b = fit([chirp, other], P, free=("Ks", "Beq1"))
    assert a.estimates == pytest.approx(b.estimates, rel=1e-12)
    with pytest.raises(LogError, match="item 1 of the logs to merge is a str, not a Log"):
        merge(chirp, "run.csv")
    with pytest.raises(LogError, match="needs at least one Log"):
        Logs([])
    with pytest.raises(LogError, match="^prbs: .*cutoff"):
        Logs([other]).filter(900.0)


def test_merging_logs_that_share_no_signal_warns(chirp):
    velocities = Log(t=chirp.t, vm=chirp.vm, dxc=np.gradient(chirp.xc, chirp.t), dx2=np.gradient(chirp.x2, chirp.t),
                     name="speeds")
    with pytest.warns(LfjcWarning, match=r"share no measured signal \(chirp: xc, x2; speeds: dxc, dx2\)"):
        logs = merge(chirp, velocities)
    assert logs.signals == () and len(logs) == 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert merge(chirp, dataclasses.replace(velocities, x2=chirp.x2)).signals == ("x2",)  # one shared: no warning


def test_plot_method_and_command(chirp, tmp_path, capsys):
    fig = chirp.plot()
    assert [ax.get_ylabel() for ax in fig.axes] == ["position (mm)", "motor voltage Vm (V)"]
    chirp.to_csv(tmp_path / "c.csv")
    assert main(["plot", str(tmp_path / "c.csv"), "--decimate", "4", "--detrend", "mean", "--lowpass", "20",
                 "--out", str(tmp_path / "c.png")]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{tmp_path / 'c.csv'}: 1001 samples at 250 Hz over 4 s"
    assert any(line.split()[:2] == ["x2", "m"] for line in out) and (tmp_path / "c.png").stat().st_size > 0
    assert main(["plot", str(tmp_path / "c.csv"), "--out", str(tmp_path / "c.xyz")]) == 2
    assert "unsupported format '.xyz'" in capsys.readouterr().err
    assert main(["plot", str(tmp_path / "c.csv"), "--out", str(tmp_path / "c.csv")]) == 2
    assert "is one of the input files" in capsys.readouterr().err
