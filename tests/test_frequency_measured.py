"""The measured frequency response: sine runs against the model within their uncertainty, the
transient cut, Welch estimates with coherence, and bad input as our errors."""

import dataclasses

import numpy as np
import pytest
from scipy import stats
from test_frequency_common import HANDOUT, SWEEP, TRUE, sine_run, sweep

from estimation.errors import FrequencyError
from estimation.frequency.compare import compare, simulated_measurement
from estimation.frequency.measure import measure
from estimation.frequency.sine import sine_response
from estimation.frequency.welch import welch_response
from lfjc_opt import Log, frequency_response, synthesize
from lfjc_opt.simulation.plant import simulate_states


def test_sine_runs_match_the_model_within_their_uncertainty():
    """Every point of a noisy, quantised sweep lies within its 99 % interval (Student t over the
    steady periods) of the true rig's response; the normalised errors have RMS about 1."""
    z = []
    for log in sweep():
        r = sine_response(log)
        assert 0.0 <= r.transient < 8.0 - 2.0 / r.frequency and r.periods >= 2
        assert r.frequency == pytest.approx(float(log.name.split()[1]), rel=1e-6)
        G = frequency_response(TRUE, [r.frequency])
        limit = stats.t.ppf(0.995, r.periods - 1)
        for name, p in r.outputs.items():
            g = G.response[name][0]
            zg = (p.gain - abs(g)) / p.gain_std
            zp = np.degrees(np.angle(p.response / g)) / p.phase_std
            assert abs(zg) < limit and abs(zp) < limit, (r.name, name, zg, zp)
            z += [zg, zp]
    assert len(z) == 4 * len(SWEEP)
    assert 0.4 < np.sqrt(np.mean(np.square(z))) < 2.0


def test_noise_free_run_is_exact_after_the_cut_transient():
    t = np.arange(16001) / 1000.0
    u = 1.5 * np.sin(2 * np.pi * 0.5 * t)
    x = simulate_states(TRUE, t, u)
    log = Log(t=t, vm=u, xc=x[:, 0], x2=x[:, 1], dxc=x[:, 2], name="clean")
    r = sine_response(log)
    G = frequency_response(TRUE, [0.5], ("xc", "x2", "dxc"))
    for name in ("xc", "x2"):  # positions: the transient and the integrator's offset removed
        assert r.outputs[name].response == pytest.approx(G.response[name][0], rel=1e-6)
    assert r.outputs["dxc"].response == pytest.approx(G.response["dxc"][0], rel=1e-4)
    assert r.transient >= 2.0  # the start-up decays over ~0.4 s time constants: whole periods cut
    # the same with the transient given, and without it (the start-up biases the estimate)
    assert sine_response(log, transient=4.0).outputs["xc"].response == pytest.approx(G.response["xc"][0], rel=1e-6)
    assert abs(sine_response(log, transient=0.0).outputs["x2"].response / G.response["x2"][0] - 1) > 1e-3


def test_a_sine_that_starts_late_is_cut_and_one_that_stops_is_an_error():
    t = np.arange(10001) / 1000.0
    u = np.where(t >= 1.5, 2.0 * np.sin(2 * np.pi * 2.0 * (t - 1.5)), 0.0)
    x = simulate_states(TRUE, t, u)
    r = sine_response(Log(t=t, vm=u, xc=x[:, 0], x2=x[:, 1], name="late"))
    assert r.transient > 1.5
    assert r.outputs["x2"].response == pytest.approx(frequency_response(TRUE, [2.0]).response["x2"][0], rel=1e-5)
    gap = np.where((t > 6.0) & (t < 7.0), 0.0, u)
    with pytest.raises(FrequencyError, match=r"amplitude drops.*\(t = 6 s\)"):
        sine_response(Log(t=t, vm=gap, xc=x[:, 0], x2=x[:, 1], name="gap"))


def test_an_encoder_that_never_moves_is_unresolved():
    log = sine_run(8.0)
    still = dataclasses.replace(log, x2=np.zeros(log.n))
    r = sine_response(still)
    assert "x2" not in r.outputs and "constant" in r.unresolved["x2"] and "xc" in r.outputs


def test_welch_estimate_of_a_chirp_with_its_coherence():
    log = synthesize("chirp", TRUE, duration=20.0, amplitude=3.0, seed=3, signal_options={"f0": 0.2, "f1": 10.0})
    est = welch_response(log, segment=4.0)
    for name, pts in est.items():
        G = frequency_response(TRUE, pts.frequency, (name,)).response[name]
        good = pts.coherence > 0.95
        assert good.mean() > 0.8
        assert np.median(np.abs(pts.response[good] / G[good] - 1)) < 0.06
        assert np.all(pts.gain_std > 0) and pts.frequency.min() > 0 and pts.frequency.max() <= 10.5
    # a PRBS excites far above the rig's bandwidth: there only encoder noise is left, incoherent
    prbs = synthesize("prbs", TRUE, duration=8.0, amplitude=1.0, seed=4, signal_options={"hold": 0.005})
    pts = welch_response(prbs, ("x2",), segment=2.0, band=(40.0, 100.0))["x2"]
    assert np.median(pts.coherence) < 0.3


def test_measure_takes_sine_and_broadband_logs_together():
    chirp = synthesize("chirp", TRUE, duration=10.0, amplitude=3.0, seed=1)
    m = measure([sine_run(2.0), sine_run(4.0), chirp])
    assert [r.name for r in m.sine_runs] == ["sine 2 Hz", "sine 4 Hz"]
    xc = m.points["xc"]
    assert xc.coherence is None and np.all(np.diff(xc.frequency) >= 0)
    assert xc.sources.count("chirp") == xc.frequency.size - 2


def test_bad_input_is_a_clear_error():
    log = sine_run(1.0)
    with pytest.raises(FrequencyError, match="at least two"):
        sine_response(log.window(0.0, 1.5))
    with pytest.raises(FrequencyError, match="aliased: a sine at 400 Hz gives the same samples.*Nyquist"):
        sine_response(log, frequency=600.0)
    with pytest.raises(FrequencyError, match="input vm is constant"):
        sine_response(dataclasses.replace(log, vm=np.zeros(log.n)))
    with pytest.raises(FrequencyError, match="not a sine run"):
        sine_response(synthesize("prbs", TRUE, duration=4.0, seed=2))
    with pytest.raises(FrequencyError, match="no dxc.*dxc, dx2"):
        sine_response(log, ("dxc",))
    with pytest.raises(FrequencyError, match="unknown output"):
        sine_response(log, ("v1",))
    with pytest.raises(FrequencyError, match="distinct"):
        measure([log, log])
    with pytest.raises(FrequencyError, match="segment"):
        welch_response(log, segment=0.001)


def test_sines_at_or_near_nyquist_are_refused_as_aliased():
    """At 1 kHz a 600 Hz sine samples as a 400 Hz one, and the held 400 Hz input has a 600 Hz
    image of 2/3 its amplitude: neither is a measured point. At exactly 500 Hz the samples are
    round-off around zero."""
    for f, found in ((600.0, 400.0), (400.0, 400.0), (250.0, 250.0)):
        with pytest.raises(FrequencyError, match=rf"a sine at {found:g} Hz in a log sampled at 1000 Hz is aliased"):
            sine_response(sine_run(f, duration=1.0))
    with pytest.raises(FrequencyError, match="varies by .* only, so there is no excitation .* Nyquist .* aliased"):
        sine_response(sine_run(500.0, duration=1.0))
    assert sine_response(sine_run(20.0, duration=2.0)).outputs       # well below: a point


def test_all_zero_log_and_a_sine_cut_short_say_what_is_wrong():
    log = sine_run(2.0)
    zero = dataclasses.replace(log, vm=np.zeros(log.n), xc=np.zeros(log.n), x2=np.zeros(log.n))
    with pytest.raises(FrequencyError, match="the input vm is constant, so there is no excitation"):
        measure(zero)
    short = measure(log.window(0.0, 0.2))       # 0.4 periods: not a sine run, taken as broadband
    with pytest.raises(FrequencyError, match="every Welch bin has a coherence below 0.5"):
        compare(short.points, {"handout": HANDOUT})


def test_velocities_logged_as_positions_are_caught():
    """A velocity-only log read with its velocities mapped to xc, x2: against the model its gain
    grows as f and leads by 90°, which compare reports instead of scoring it."""
    runs = []
    for f in (0.5, 1.0, 2.0, 5.0):
        v = sine_run(f, velocities=True)
        runs.append(Log(t=v.t, vm=v.vm, xc=v.dxc, x2=v.dx2, name=v.name))
    m = measure(runs)
    with pytest.raises(FrequencyError, match="velocity logged as xc.*dxc, dx2"):
        compare(m.points, {"truth": TRUE})
    # mapped right, the same runs score as the truth
    right = measure([Log(t=r.t, vm=r.vm, dxc=r.xc, dx2=r.x2, name=r.name) for r in runs])
    assert compare(right.points, {"truth": TRUE})["truth"].chi2 < 5.0


def test_simulated_comparison_shares_the_estimators_bias():
    """Welch's windows bias a lightly damped resonance (the truth's transfer function misses the
    chirp's bins by many standard errors); the truth simulated on the same input and estimated the
    same way does not, while a wrong rig still does."""
    chirp = synthesize("chirp", TRUE, duration=20.0, amplitude=3.0, seed=3, signal_options={"f0": 0.2, "f1": 10.0})
    m = measure([chirp], segment=4.0)
    models = {"truth": TRUE, "handout": HANDOUT}
    simulated = {k: simulated_measurement(p, [chirp], m) for k, p in models.items()}
    linear, nonlinear = compare(m.points, models), compare(m.points, models, simulated=simulated)
    assert linear["truth"].chi2 > 10
    assert nonlinear["truth"].chi2 < 1.5 and nonlinear["truth"].phase_rms_deg < 1.0
    assert nonlinear["handout"].chi2 > 20


def test_bode_figure_in_db_with_full_curves_readable_ticks_and_the_unresolved_points(tmp_path):
    """Gains in dB re 1 m/V on request, every model curve over all outputs' frequencies (x2 is
    measured at fewer of them), tick labels that do not overlap, a title, and the run that did
    not resolve x2 marked with its frequency."""
    import matplotlib

    matplotlib.use("Agg")
    from estimation import bode_figure

    measured = measure([sine_run(1.0), sine_run(3.0), sine_run(40.0, amplitude=0.3, duration=3.0)])
    assert list(measured.points["x2"].frequency) == pytest.approx([1.0, 3.0])    # 40 Hz: unresolved
    fig = bode_figure(measured, {"truth": TRUE, "handout": HANDOUT}, db=True)
    gain_axes, phase_axes = fig.axes[:2], fig.axes[2:]
    assert [ax.get_ylabel() for ax in gain_axes] == ["|xc / Vm| (dB re 1 m/V)", "|x2 / Vm| (dB re 1 m/V)"]
    assert fig._suptitle.get_text().startswith("Frequency response of xc, x2 to the motor voltage Vm")  # noqa: SLF001
    for ax in gain_axes + phase_axes:
        curves = [line for line in ax.get_lines() if len(line.get_xdata()) > 100]
        assert len(curves) == 2 and all(c.get_xdata()[0] < 1.0 and c.get_xdata()[-1] > 40.0 for c in curves)
    truth = next(line for line in gain_axes[1].get_lines() if len(line.get_xdata()) > 100)
    f = np.asarray(truth.get_xdata())
    assert truth.get_ydata() == pytest.approx(20 * np.log10(frequency_response(TRUE, f).gain("x2")), rel=1e-9)
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "x2 not resolved (within its noise) at 40 Hz" in legend
    fig.canvas.draw()
    for ax in phase_axes:                                  # the gain panels share their frequency axis
        boxes = [t.get_window_extent() for t in ax.get_xticklabels(minor=True) + ax.get_xticklabels()
                 if t.get_visible() and t.get_text()]
        assert boxes and not any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1:])
    forced = bode_figure(measured.points, {"handout": HANDOUT}, input="force", db=True)
    assert forced.axes[0].get_ylabel() == "|xc / Fc| (dB re 1 m/V)" and "volt units" in forced._suptitle.get_text()  # noqa: SLF001
    fig.savefig(tmp_path / "bode.png")
