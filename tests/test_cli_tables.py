"""The CLI's habits: results as aligned tables with units or as JSON (``--json``), progress bars of
counted work (a terminal or ``--progress`` only), options given by their full names only."""

from __future__ import annotations

import io
import json

import pytest

from lfjc_opt.cli import messages
from lfjc_opt.cli.main import build_parser, main
from lfjc_opt.cli.messages import Progress
from lfjc_opt.cli.tables import figures_table, format_table, print_result

#: The subcommands that print results (the others write files and say so).
RESULT_COMMANDS = ("model", "simulate", "plot", "compare", "identify", "free-oscillation", "fit", "bode", "design",
                   "mpc", "robustness", "export")


def _subcommands() -> dict:
    return next(a for a in build_parser()._actions if a.dest == "command").choices


def test_a_table_aligns_numbers_right_and_text_left():
    text = format_table(["figure", "unit", "MPC", "LQR"], [["overshoot", "%", 5.39507, 8.1],
                                                           ["solver", "", "daqp", None]])
    lines = text.splitlines()
    assert lines == ["figure     unit    MPC  LQR",
                     "overshoot  %     5.395  8.1",
                     "solver            daqp    -"]
    with pytest.raises(ValueError, match="have other than the header's 2 values"):
        format_table(["a", "b"], [[1, 2, 3]])


def test_figures_table_has_a_row_per_figure_and_a_column_per_result():
    text = figures_table({"MPC": {"iae": 0.016, "solver": "daqp"}, "LQR": {"iae": 0.02, "ok": True}},
                         {"iae": "m·s"})
    rows = [line.split() for line in text.splitlines()]
    assert rows == [["figure", "unit", "MPC", "LQR"], ["iae", "m·s", "0.016", "0.02"],
                    ["solver", "daqp", "-"], ["ok", "-", "yes"]]


def test_print_result_prints_the_table_or_the_same_figures_as_json(capsys):
    result = {"MPC": {"iae": 0.016, "settling_time": float("inf")}}
    print_result(result, True, lambda: pytest.fail("the table is not made for --json"))
    assert json.loads(capsys.readouterr().out) == {"MPC": {"iae": 0.016, "settling_time": None}}
    print_result(result, False, lambda: figures_table(result, {"iae": "m·s", "settling_time": "s"}))
    assert ["settling_time", "s", "inf"] in [line.split() for line in capsys.readouterr().out.splitlines()]


def test_mpc_prints_one_row_per_figure_with_its_unit(capsys):
    assert main(["mpc", "--N", "10", "--duration", "0.5", "--compare-lqr"]) == 0
    rows = {line.split()[0]: line.split()[1:] for line in capsys.readouterr().out.splitlines()}
    assert rows["figure"] == ["unit", "MPC", "LQR", "(clipped)"]
    assert rows["peak_voltage"][0] == "V" and rows["iae"][0] == "m·s" and rows["solver"] == ["daqp", "-"]
    assert max(len(line) for line in rows) < 100


@pytest.mark.parametrize("command", RESULT_COMMANDS)
def test_every_command_that_prints_results_has_json(command):
    assert "--json" in _subcommands()[command]._option_string_actions


def test_simulate_says_what_it_wrote_as_text_or_json(tmp_path, capsys):
    args = ["simulate", "--kind", "sine", "--frequencies", "1,2", "--duration", "0.5", "--rate", "200",
            "--out", str(tmp_path / "sweep")]
    assert main([*args, "--json"]) == 0
    written = json.loads(capsys.readouterr().out)["written"]
    assert [(w["frequency"], w["seed"], w["samples"], w["rate"]) for w in written] == [(1.0, 0, 101, 200.0),
                                                                                    (2.0, 1, 101, 200.0)]
    assert all((tmp_path / "sweep" / f"sine_{f}Hz.csv").is_file() for f in (1, 2))
    assert main(args) == 0
    assert capsys.readouterr().out.splitlines()[1] == f"wrote {tmp_path / 'sweep' / 'sine_2Hz.csv'}: sine, 2 Hz, " \
                                                      "101 samples at 200 Hz"


def test_export_says_what_it_wrote_as_json(tmp_path, capsys, daqp_sdist):
    assert main(["export", "--N", "5", "--estimator", "none", "--out", str(tmp_path / "c"), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["summary"].startswith("N = 5, Ts = 0.01 s, 5 inputs") and result["replaced"] is False
    assert result["files"][:2] == ["lfjc_mpc.c", "lfjc_mpc.h"] and result["ram_bytes"] > 0
    assert all((tmp_path / "c" / name).exists() for name in result["files"])


def test_no_parser_takes_an_abbreviation():
    parser = build_parser()
    assert parser.allow_abbrev is False
    assert [name for name, sub in _subcommands().items() if sub.allow_abbrev is not False] == []


def test_counted_work_shows_a_bar_only_on_a_terminal_or_with_progress():
    plain = io.StringIO()
    with Progress("fit", stream=plain, delay=0.0, interval=0.0, heartbeat=False) as show:
        show.count(1, 4, "plain, held out run1", "fit")
    assert plain.getvalue().startswith("fit: 1/4 done") and "|" not in plain.getvalue()
    messages.set_bars(True)
    try:
        barred = io.StringIO()
        with Progress("fit", stream=barred, delay=0.0, heartbeat=False) as show:
            show.count(1, 4, "plain, held out run1", "fit")
            show.count(4, 4, "plain, held out run4", "fit")
    finally:
        messages.set_bars(False)
    assert "4/4 [" in barred.getvalue() and "fit/s" in barred.getvalue() and "held out run4" in barred.getvalue()


def test_quiet_silences_the_bar_too():
    messages.set_bars(True)
    messages.set_quiet(True)
    try:
        stream = io.StringIO()
        with Progress("fit", stream=stream, delay=0.0, heartbeat=False) as show:
            show.count(1, 2, "x")
    finally:
        messages.set_bars(False)
        messages.set_quiet(False)
    assert stream.getvalue() == ""
