"""The command line's conventions: defaults in help, --version, the subcommand's usage on a bad
option, --quiet, one progress display, warnings as ``lfjc-opt: warning: …``, simulate's input
settings, trimming logs, plausibility of the inputs."""

import argparse
import io
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from lfjc_opt import Log, __version__, read_log
from lfjc_opt.cli import log_options, messages, values
from lfjc_opt.cli.argtypes import bounded_float, bounded_int, finite_float
from lfjc_opt.cli.log_options import read_logs
from lfjc_opt.cli.main import build_parser, main
from lfjc_opt.cli.messages import Progress
from lfjc_opt.errors import OptionError


def _help(*command: str) -> None:
    with pytest.raises(SystemExit):
        build_parser().parse_args([*command, "--help"])


def test_help_shows_defaults(capsys):
    _help("simulate")
    out = capsys.readouterr().out
    assert "length (s) (default: 5.0)" in out and "(default: free-oscillation)" in out
    assert "chirp: start frequency (Hz); default: 0.2" in out and "(default: None)" not in out
    _help("mpc")
    out = capsys.readouterr().out
    assert "(default: 50)" in out and "(default: 0.01)" in out and "(default: False)" not in out


def test_top_level_help_and_version(capsys):
    _help()
    out = " ".join(capsys.readouterr().out.split())
    assert "fit least-squares fit of the two-mass model to logs (CSV or .mat)" in out
    assert "free-oscillation closed-form Ks, Beq2 from a free-oscillation log (CSV or .mat)" in out
    assert "all values in SI units" in out
    with pytest.raises(SystemExit):
        build_parser().parse_args(["--version"])
    assert capsys.readouterr().out.strip() == f"lfjc-opt {__version__}"


def test_unknown_option_prints_the_subcommands_usage(capsys):
    with pytest.raises(SystemExit) as info:
        main(["model", "--bogus"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.startswith("usage: lfjc-opt model") and "unrecognized arguments: --bogus" in err


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--duration", "nan", "--out", "a.csv"], "argument --duration: 'nan' is not a finite number"),
    (["simulate", "--rate", "-5", "--out", "a.csv"], "argument --rate: '-5' is not positive"),
    (["fit", "run.csv", "--substeps", "100000"], "argument --substeps: 100000 is outside [1, 1000]"),
    (["fit", "run.csv", "--spacing", "1e-9"],
     "argument --spacing: '1e-9' is below the smallest value, 1e-05 s (the shortest sample time of a log)"),
    (["compare", "run.csv", "--spacing", "1e-9"], "argument --spacing: '1e-9' is below the smallest value, 1e-05 s"),
])
def test_bad_numbers_are_refused_by_the_parser(capsys, argv, message):
    with pytest.raises(SystemExit):
        main(argv)
    assert message in capsys.readouterr().err


def test_simulate_sets_the_chirp_band_and_prbs_hold(tmp_path, capsys):
    assert main(["simulate", "--kind", "chirp", "--f0", "1", "--f1", "4", "--duration", "1", "--quiet",
                 "--out", str(tmp_path / "c.csv")]) == 0
    log = read_log(tmp_path / "c.csv")
    assert log.description.startswith("chirp ±3 V, 1–4 Hz; 1 s at 1000 Hz")
    crossings = np.flatnonzero(np.diff(np.sign(log.vm[1:])) != 0).size
    assert 4 <= crossings <= 6  # 2.5 cycles of a 1-4 Hz sweep in 1 s: about 5 sign changes
    assert capsys.readouterr().err == ""
    assert main(["simulate", "--kind", "prbs", "--hold", "0.2", "--duration", "1", "--out", str(tmp_path / "p.csv")]) == 0
    vm = read_log(tmp_path / "p.csv").vm
    assert np.all(np.flatnonzero(np.diff(vm)) % 200 == 199)  # switches only at multiples of the hold
    assert main(["simulate", "--kind", "chirp", "--hold", "0.2", "--out", str(tmp_path / "x.csv")]) == 2
    assert "--hold sets the prbs input, but --kind is chirp" in capsys.readouterr().err


def test_warnings_print_as_ours_and_are_marked_in_the_log(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "lfjc_opt", "simulate", "--kind", "square", "--amplitude", "15",
                           "--duration", "0.5", "--out", str(tmp_path / "s.csv")], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "lfjc-opt: warning: amplitude 15 V exceeds the amplifier's limit v_max = 10 V" in proc.stderr
    assert ".py:" not in proc.stderr and "warnings.warn" not in proc.stderr
    log = read_log(tmp_path / "s.csv")
    assert "warning: amplitude 15 V exceeds" in log.description and np.max(np.abs(log.vm)) == 10.0


def test_cart_leaving_the_track_is_warned(tmp_path, capsys):
    assert main(["simulate", "--kind", "step", "--duration", "2", "--out", str(tmp_path / "s.csv")]) == 0
    assert "lfjc-opt: warning: xc leaves the track (±0.407 m)" in capsys.readouterr().err
    assert "xc leaves the track" in read_log(tmp_path / "s.csv").description


def test_release_offset_off_the_track_is_an_error(tmp_path, capsys):
    assert main(["simulate", "--x2-0", "10", "--out", str(tmp_path / "f.csv")]) == 2
    assert "x2_0 = 10 m is off the track (±0.407 m from centre)" in capsys.readouterr().err
    assert not (tmp_path / "f.csv").exists()


def test_read_logs_trims_with_start_and_stop(tmp_path):
    t = np.arange(1001) * 1e-3
    Log(t=t, vm=np.zeros_like(t), x2=np.sin(t)).to_csv(tmp_path / "a.csv")
    parser = argparse.ArgumentParser()
    log_options.add_log_options(parser)
    (log,) = read_logs([str(tmp_path / "a.csv")], parser.parse_args(["--start", "0.25", "--stop", "0.5"]))
    assert log.t[0] == pytest.approx(0.25) and log.t[-1] == pytest.approx(0.5)
    with pytest.raises(Exception, match="--start/--stop on .*a.csv: .*lies outside"):
        read_logs([str(tmp_path / "a.csv")], parser.parse_args(["--start", "5"]))


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_one_display_and_waits_a_second(monkeypatch):
    clock = iter(np.arange(0.0, 100.0, 0.5))
    monkeypatch.setattr(messages.time, "monotonic", lambda: float(next(clock)))
    stream = io.StringIO()
    show = Progress("fit", stream=stream, interval=2.0, heartbeat=False)
    for k in range(8):
        show(f"iteration {k}")
    show.close()
    # Calls at 0.5, 1.0, ..., 4.0 s: nothing before 1 s, then a line at most every 2 s.
    assert stream.getvalue().splitlines() == ["fit: iteration 1 (1 s)", "fit: iteration 5 (3 s)"]
    tty = _Terminal()
    with Progress("fit", stream=tty, delay=0.0, heartbeat=False) as show:
        show("a")
        show("b")
    assert tty.getvalue().count("\n") == 1 and "\r\x1b[Kfit: b" in tty.getvalue() and "done in" in tty.getvalue()


def test_progress_shows_a_long_call_on_a_log_file_too():
    """The heartbeat writes the state while the work sits in one call that reports nothing."""
    stream = io.StringIO()
    with Progress("robustness", stream=stream, delay=0.1, start="drawing 10000000 rigs"):
        deadline = time.monotonic() + 30.0
        while not stream.getvalue() and time.monotonic() < deadline:
            time.sleep(0.05)                     # the work: no update at all
    lines = stream.getvalue().splitlines()
    assert lines and lines[0].startswith("robustness: drawing 10000000 rigs (") and lines[0].endswith(" s)")
    quiet = io.StringIO()
    with Progress("fit", stream=quiet, delay=60.0):
        time.sleep(0.3)
    assert quiet.getvalue() == ""               # a short job stays quiet


def test_progress_counts_the_work_done_and_estimates_the_time_left(monkeypatch):
    clock = iter([0.0, 10.0, 10.0, 30.0, 30.0])  # the start, then twice per call
    monkeypatch.setattr(messages.time, "monotonic", lambda: float(next(clock)))
    stream = io.StringIO()
    show = Progress("fit", stream=stream, interval=0.0, heartbeat=False)
    show.count(2, 8, "plain, held out run7")   # 2 of 8 in 10 s: 30 s to go
    show.count(8, 8, "plain, held out run9")
    assert stream.getvalue().splitlines() == ["fit: 2/8 done, about 30 s left: plain, held out run7 (10 s)",
                                              "fit: 8/8 done: plain, held out run9 (30 s)"]


def test_quiet_silences_progress(monkeypatch):
    stream = io.StringIO()
    messages.set_quiet(True)
    try:
        Progress("x", stream=stream, delay=0.0).update("y")
    finally:
        messages.set_quiet(False)
    assert stream.getvalue() == ""


def test_argparse_types():
    assert bounded_int(1, 10)("5") == 5
    for text in ("0", "11", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            bounded_int(1, 10)(text)
    with pytest.raises(argparse.ArgumentTypeError, match="not a finite number"):
        finite_float("inf")
    assert bounded_float(0.5, 2.0)("2") == 2.0 and bounded_float(0.5)("1e300") == 1e300
    with pytest.raises(argparse.ArgumentTypeError, match=r"'2.5' is above the largest value, 2 V"):
        bounded_float(0.5, 2.0, "V")("2.5")


def test_json_output_is_strict_json_with_null_for_non_finite_numbers(capsys):
    from lfjc_opt.cli.outputs import jsonable, print_json

    print_json({"settling_time": float("inf"), "error": np.float64("nan"), "ok": np.arange(2), "x": 1.5})
    text = capsys.readouterr().out
    assert "Infinity" not in text and "NaN" not in text
    assert json.loads(text) == {"settling_time": None, "error": None, "ok": [0, 1], "x": 1.5}
    assert jsonable([np.float32(-np.inf)]) == [None]


@pytest.mark.parametrize("call, message", [
    (lambda: values.parse_list("Ks,,Beq1", "--free"), "--free 'Ks,,Beq1' has an empty item"),
    (lambda: values.parse_list("", "--free"), "--free is empty"),
    (lambda: values.parse_list("Ks,Ks", "--free"), "--free names Ks more than once"),
    (lambda: values.parse_list("1,x", "--q", values.number, count=2), "--q: item 'x': 'x' is not a number"),
    (lambda: values.parse_list("1,2,3", "--q", values.number, count=2), "--q takes 2 comma-separated values"),
    (lambda: values.parse_map("Ks", "--bounds"), "--bounds takes name=value items separated by commas"),
    (lambda: values.parse_map("=1", "--bounds"), "got '=1'"),
    (lambda: values.parse_map("Ks=1:0", "--bounds", values.interval), "lower bound must be below the upper"),
    (lambda: values.parse_map("Ks=1", "--bounds", values.interval), "'1' is not lower:upper"),
    (lambda: values.parse_map("Ks=5%,Ks=1%", "--spread", values.fraction), "--spread gives Ks more than once"),
    (lambda: values.parse_map("Ks=-5%", "--spread", values.fraction), "'-5' is negative"),
    (lambda: values.parse_map("Ks=inf", "--spread", values.fraction), "not a finite number"),
])
def test_one_option_parser_names_the_option_and_the_item(call, message):
    with pytest.raises(OptionError) as raised:
        call()
    assert message in str(raised.value) and isinstance(raised.value, ValueError)


def test_option_parser_reads_what_it_is_given():
    assert values.parse_list(" Ks , Beq1 ", "--free") == ("Ks", "Beq1")
    assert values.parse_list("", "--outputs", allow_empty=True) == ()
    assert values.parse_map("Ks=10:500,Mc=0.1:", "--bounds", values.interval) == {"Ks": (10.0, 500.0),
                                                                                  "Mc": (0.1, math.inf)}
    assert values.parse_map("Ks=5%,Mc2=0.1", "--spread", values.fraction) == {"Ks": 0.05, "Mc2": 0.1}
    assert values.parse_list("1,1", "--coulomb", values.nonnegative, unique=False) == (1.0, 1.0)


def test_an_abbreviated_option_is_refused_not_taken_for_the_full_one(capsys):
    from lfjc_opt.cli.main import main  # noqa: PLC0415

    with pytest.raises(SystemExit) as stop:
        main(["fit", "run.csv", "--fre", "Ks"])
    assert stop.value.code == 2 and "unrecognized arguments: --fre" in capsys.readouterr().err
