"""The robustness command's inputs and outputs: strict fit and rigs files, the output folder
written as a whole, Dask addresses that are wrong or do not answer, warnings from workers once,
a failed study's exit status, progress on a log file."""

import json
import socket
import threading

import pytest

from lfjc_opt import LfjcError
from lfjc_opt.cli.main import main
from lfjc_opt.cli.messages import Progress

SHORT = ["--duration", "0.5", "--executor", "inprocess"]


def _fit_file(tmp_path, **changes):
    data = {"estimates": {"Ks": 158.0, "Beq2": 1.15}, "stderr": {"Ks": 3.0, "Beq2": 0.02},
            "correlation": [[1.0, 0.3], [0.3, 1.0]], "converged": True, **changes}
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(data))
    return str(path)


@pytest.mark.parametrize("changes, message", [
    ({"estimates": {"Ks": True, "Beq2": 1.15}}, "estimates of Ks must be a number, got True"),
    ({"estimates": {"Ks": "160", "Beq2": 1.15}}, "estimates of Ks must be a number, got '160'"),
    ({"stderr": {"Ks": -3.0, "Beq2": 0.02}}, "stderr of Ks must be non-negative, got -3.0"),
    ({"stderr": {"Ks": 3.0}}, "stderr names ['Ks'], the estimates ['Beq2', 'Ks']"),
    ({"estimates": [158.0, 1.15]}, "estimates must be a non-empty object of name: number"),
    ({"correlation": [[1.0, "x"], [0.3, 1.0]]}, "correlation must be numeric"),
    ({"correlation": [[1.0, 0.3]]}, "correlation must have shape (2, 2)"),
])
def test_fit_file_is_read_strictly(tmp_path, capsys, changes, message):
    assert main(["robustness", "--fit", _fit_file(tmp_path, **changes), "--n", "2", *SHORT]) == 2
    err = capsys.readouterr().err
    assert message in err and "fit file" in err and "Traceback" not in err


@pytest.mark.parametrize("rigs, message", [
    ([{"Kss": 150.0}], "rig 0: cannot vary ['Kss']; valid names: Rm"),
    ([{}, {"Ks": "160"}], "rig 1: Ks must be a number, got '160' (str)"),
    ([{"Ks": True}], "rig 0: Ks must be a number, got True (bool)"),
    ([{"Ks": 150.0, "units": {"Ks": "N/mm"}}], "rig 0: 'units' must give rig fields their SI units"),
    ([], "non-empty JSON list of objects"),
])
def test_rigs_file_names_the_rig_and_key(tmp_path, capsys, rigs, message):
    path = tmp_path / "rigs.json"
    path.write_text(json.dumps(rigs))
    assert main(["robustness", "--rigs", str(path), *SHORT]) == 2
    assert message in capsys.readouterr().err


def test_empty_rig_is_the_nominal_one(tmp_path, capsys):
    path = tmp_path / "rigs.json"
    path.write_text(json.dumps([{}, {"Ks": 160.0, "units": {"Ks": "N/m"}}]))
    assert main(["robustness", "--rigs", str(path), "--json", *SHORT]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["counts"]["ok"] == 2 and report["counts"]["nonphysical"] == 0


def test_out_folder_is_written_as_a_whole_and_a_failed_study_exits_1(tmp_path, capsys):
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    good.write_text(json.dumps([{"Ks": 150.0}]))
    bad.write_text(json.dumps([{"Ks": -1.0}, {"Beq2": -1.0}]))
    out = tmp_path / "study"
    assert main(["robustness", "--rigs", str(good), "--out", str(out), *SHORT]) == 0
    assert {p.name for p in out.iterdir()} == {"summary.json", "samples.csv", "robustness.png"}
    capsys.readouterr()
    # every rig fails: exit 1, and the folder holds this run's files only (no stale figure)
    assert main(["robustness", "--rigs", str(bad), "--out", str(out), *SHORT]) == 1
    captured = capsys.readouterr()
    assert "none of the 2 rigs ran" in captured.err and "wrote" in captured.err and "robustness.png" not in captured.err
    assert {p.name for p in out.iterdir()} == {"summary.json", "samples.csv"}
    assert json.loads((out / "summary.json").read_text())["counts"]["nonphysical"] == 2
    assert (out / "samples.csv").read_text().count("nonphysical") == 2
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []     # no staging folder left
    # a link to a folder: the target is written, the link kept
    link = tmp_path / "link"
    link.symlink_to(out)
    assert main(["robustness", "--rigs", str(good), "--out", str(link), *SHORT]) == 0
    assert link.is_symlink() and (out / "robustness.png").exists()


def test_out_folder_that_is_not_ours_or_empty_is_refused(tmp_path, capsys):
    rigs = tmp_path / "rigs.json"
    rigs.write_text(json.dumps([{}]))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    for out, message in ((str(mine), "holds files other than a robustness run's (notes.txt)"),
                         ("", "--out is empty"), (str(rigs), "is a file; it must be a folder")):
        assert main(["robustness", "--rigs", str(rigs), "--out", out, *SHORT]) == 2
        assert message in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep me"


def test_duration_and_step_are_checked_before_any_rig_is_drawn(capsys):
    assert main(["robustness", "--spread", "Ks=5%", "--n", "100000", "--duration", "1e9",
                 "--executor", "inprocess"]) == 2
    assert "at most 1000000 per run" in capsys.readouterr().err
    assert main(["robustness", "--spread", "Ks=5%", "--n", "1", "--step", "1e9", "--vmax", "20",
                 "--duration", "0.3", "--executor", "inprocess"]) == 0
    err = capsys.readouterr().err
    assert "lfjc-opt: warning: --step 1e+09 m is beyond the track's end" in err
    assert "lfjc-opt: warning: --vmax 20 V is above the rig's v_max = 10 V" in err


def test_worker_warnings_show_once_without_file_and_line(capsys):
    assert main(["robustness", "--spread", "Ks=5%", "--n", "4", "--Ts", "0.06", "--duration", "0.6",
                 "--chunk", "1", "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert err.count("Ts = 0.06 s is too slow") == 1 and "lfjc-opt: warning: Ts = 0.06 s" in err
    assert "study.py" not in err and "PlausibilityWarning" not in err


def test_progress_goes_to_a_log_file_too(tmp_path, capsys, monkeypatch):
    import mpc.cli.robustness as command

    monkeypatch.setattr(command, "Progress", lambda label, **kw: Progress(label, **{**kw, "delay": 0.0}))
    assert main(["robustness", "--spread", "Ks=5%", "--n", "3", "--chunk", "1", *SHORT]) == 0
    err = capsys.readouterr().err               # not a terminal: plain lines
    assert "robustness: " in err and "\r" not in err


def _server(answer: bytes | None) -> int:
    """A TCP server on a free local port that accepts and then says nothing, or `answer`."""
    server = socket.create_server(("127.0.0.1", 0))
    held = []

    def serve() -> None:
        while True:
            conn, _ = server.accept()
            held.append(conn)
            if answer:
                conn.sendall(answer)

    threading.Thread(target=serve, daemon=True).start()
    return server.getsockname()[1]


def test_dask_addresses_are_checked_and_a_silent_peer_times_out(monkeypatch):
    pytest.importorskip("distributed", reason="Dask is an optional extra: pip install 'lfjc-opt[dask]'")
    import lfjc_opt.parallel.executors as executors

    for address, message in (("garbage", "is not tcp://HOST:PORT"), ("http://h:80", "not http://"),
                             ("inproc://x", "not inproc://"), ("tcp://127.0.0.1:99999", "port 99999 is not a TCP port"),
                             ("", "address is empty")):
        with pytest.raises(LfjcError, match=message):
            executors.DaskCluster(address)
    monkeypatch.setattr(executors, "SCHEDULER_TIMEOUT", 1.0)
    silent = f"tcp://127.0.0.1:{_server(None)}"
    with pytest.raises(LfjcError, match="accepted the connection but did not answer within 1 s"):
        executors.DaskCluster(silent).client()
    # an HTTP server's answer read as Dask frames would ask for exabytes
    http = f"tcp://127.0.0.1:{_server(b'HTTP/1.1 400 Bad Request' + 64 * b' ')}"
    with pytest.raises(LfjcError, match="answered, but not as a Dask scheduler"):
        executors.DaskCluster(http).client()


def test_dask_scheduler_address_that_answers_is_used(capsys):
    pytest.importorskip("distributed", reason="Dask is an optional extra: pip install 'lfjc-opt[dask]'")
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        assert main(["robustness", "--spread", "Ks=5%", "--n", "2", "--duration", "0.3",
                     "--scheduler", cluster.scheduler_address, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["counts"]["ok"] == 2 and report["executor"] == "DaskCluster"
