"""Output files: atomic writes (a full disk or a crash leaves the old file whole), never over an
input, output paths and figure formats checked before the work starts."""

import json
import os
import re
import resource
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from lfjc_opt import OutputError, Parameters, read_log, save_mat, synthesize
from lfjc_opt.cli.main import main
from lfjc_opt.io.files import atomic_open, atomic_write_text, check_output, write_figure

ROOT = Path(__file__).resolve().parents[1]


def _no_space(*_args, **_kwargs):
    raise OSError(28, "No space left on device")


def _leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "rig.json"
    Parameters(Ks=123.0).save(path)
    before = path.read_bytes()
    monkeypatch.setattr(os, "fsync", _no_space)
    with pytest.raises(OSError, match="No space"):
        Parameters(Ks=200.0).save(path)
    with pytest.raises(OSError, match="No space"):
        synthesize("step", duration=0.05).to_csv(path)
    assert path.read_bytes() == before and not _leftovers(tmp_path)


def _new_file_mode(folder: Path) -> int:
    """The permissions `open` gives a new file in `folder` (0o666 less the umask)."""
    probe = folder / "probe"
    probe.touch()
    mode = probe.stat().st_mode & 0o777
    probe.unlink()
    return mode


def test_atomic_write_replaces_and_keeps_permissions(tmp_path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "one")
    assert path.stat().st_mode & 0o777 == _new_file_mode(tmp_path)      # as a new file
    path.chmod(0o600)
    atomic_write_text(path, "two")
    assert path.read_text() == "two" and path.stat().st_mode & 0o777 == 0o600   # the replaced file's
    with pytest.raises(OutputError, match="mode"):
        with atomic_open(path, "a"):
            pass


def test_atomic_writes_leave_the_umask_to_other_threads(tmp_path, monkeypatch):
    """Files another thread creates meanwhile get the permissions the umask gives them: the
    writer never sets the process's umask (once it set it to 0 and back)."""
    expected = _new_file_mode(tmp_path)
    stop = threading.Event()

    def writer() -> None:
        while not stop.is_set():
            atomic_write_text(tmp_path / "a.txt", "x")

    thread = threading.Thread(target=writer)
    thread.start()
    try:
        modes = set()
        for i in range(300):
            (tmp_path / f"f{i}").touch()
            modes.add((tmp_path / f"f{i}").stat().st_mode & 0o777)
    finally:
        stop.set()
        thread.join()
    assert modes == {expected}

    def no_umask(_mask: int) -> int:
        raise AssertionError("os.umask changes the mask of every thread")

    monkeypatch.setattr(os, "umask", no_umask)
    atomic_write_text(tmp_path / "b.txt", "y")
    assert (tmp_path / "b.txt").stat().st_mode & 0o777 == expected


def test_a_folder_of_files_is_replaced_as_a_whole(tmp_path):
    """Writers that replace one folder together leave one writer's whole set, never a mix."""
    from lfjc_opt.io.files import atomic_folder

    folder = tmp_path / "study"
    errors: list[Exception] = []

    def writer(k: int) -> None:
        try:
            for i in range(10):
                with atomic_folder(folder) as staging:
                    for name in ("summary.json", "samples.csv"):
                        atomic_write_text(staging / name, f"{k}.{i}")
        except Exception as exc:  # noqa: BLE001  (any failure is the finding)
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    texts = {p.name: p.read_text() for p in folder.iterdir()}
    assert not errors and set(texts) == {"summary.json", "samples.csv"} and len(set(texts.values())) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]          # nothing left beside it
    with pytest.raises(RuntimeError), atomic_folder(folder) as staging:     # a failed write changes nothing
        atomic_write_text(staging / "summary.json", "half")
        raise RuntimeError("crash")
    assert {p.name: p.read_text() for p in folder.iterdir()} == texts


def test_link_read_only_and_empty_outputs(tmp_path, capsys):
    target = tmp_path / "rig.json"
    Parameters(Ks=100.0).save(target)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    Parameters(Ks=150.0).save(link)                        # writes the target, keeps the link
    assert link.is_symlink() and Parameters.load(target).Ks == 150.0
    target.chmod(0o444)
    with pytest.raises(OutputError, match="is read-only; refusing to replace it"):
        Parameters(Ks=200.0).save(target)
    args = ["simulate", "--kind", "step", "--duration", "0.1", "--out"]
    assert main([*args, str(target.with_suffix(".csv"))]) == 0
    target.with_suffix(".csv").chmod(0o444)
    assert main([*args, str(target.with_suffix(".csv"))]) == 2
    assert "is read-only" in capsys.readouterr().err
    assert Parameters.load(target).Ks == 150.0 and target.stat().st_mode & 0o777 == 0o444
    assert main([*args, ""]) == 2
    assert "--out is empty: give a file name" in capsys.readouterr().err


def test_output_that_is_standard_output_is_refused(tmp_path, chirp_csv):
    out = tmp_path / "fit.json"
    with open(out, "w") as stdout:   # lfjc-opt fit LOG --json --out fit.json > fit.json
        proc = subprocess.run([sys.executable, "-m", "lfjc_opt", "fit", str(chirp_csv), "--json", "--out", str(out)],
                              stdout=stdout, stderr=subprocess.PIPE, text=True)
    assert proc.returncode == 2 and "is where standard output goes" in proc.stderr


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, resource.RLIM_INFINITY))


def test_full_disk_in_a_subprocess(tmp_path):
    old = tmp_path / "old.csv"
    synthesize("chirp", duration=0.05).to_csv(old)
    before = old.read_bytes()
    proc = subprocess.run([sys.executable, "-m", "lfjc_opt", "simulate", "--duration", "0.2", "--out", "old.csv"],
                          cwd=tmp_path, capture_output=True, text=True, preexec_fn=_limited,
                          env=dict(os.environ, PYTHONDONTWRITEBYTECODE="1"))
    assert proc.returncode == 2 and "lfjc-opt: error:" in proc.stderr and "Traceback" not in proc.stderr
    assert "File too large: 'old.csv'" in proc.stderr           # the error names the file
    assert old.read_bytes() == before and not _leftovers(tmp_path)


def test_parallel_saves_never_show_a_partial_file(tmp_path):
    path = tmp_path / "rig.json"
    Parameters().save(path)
    errors: list[Exception] = []
    stop = threading.Event()

    def writer(k: int) -> None:
        for i in range(25):
            Parameters(Ks=100.0 + k + i / 100).save(path)

    def reader() -> None:
        while not stop.is_set():
            try:
                Parameters.load(path)
            except Exception as exc:  # noqa: BLE001  (any failure is the finding)
                errors.append(exc)

    watch = threading.Thread(target=reader)
    watch.start()
    writers = [threading.Thread(target=writer, args=(k,)) for k in range(8)]
    for t in writers:
        t.start()
    for t in writers:
        t.join()
    stop.set()
    watch.join()
    assert not errors and 100.0 <= Parameters.load(path).Ks < 108.0 and not _leftovers(tmp_path)


def test_mat_and_figure_writes_are_atomic(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    log = synthesize("step", duration=0.05)
    save_mat(log, tmp_path / "run.mat")
    fig = plt.figure()
    write_figure(fig, tmp_path / "f.png")
    before = (tmp_path / "run.mat").read_bytes(), (tmp_path / "f.png").read_bytes()
    monkeypatch.setattr(os, "fsync", _no_space)
    with pytest.raises(OSError):
        save_mat(log, tmp_path / "run.mat")
    with pytest.raises(OSError):
        write_figure(fig, tmp_path / "f.png")
    plt.close(fig)
    assert ((tmp_path / "run.mat").read_bytes(), (tmp_path / "f.png").read_bytes()) == before
    with pytest.raises(OutputError, match="unsupported format '.xyz'.*png"):
        write_figure(fig, tmp_path / "f.xyz")


def test_check_output(tmp_path):
    (tmp_path / "in.csv").write_text("x")
    with pytest.raises(OutputError, match="one of the input files"):
        check_output(tmp_path / "sub" / ".." / "in.csv", inputs=[tmp_path / "in.csv"])
    with pytest.raises(OutputError, match="does not exist"):
        check_output(tmp_path / "missing" / "a.json")
    with pytest.raises(OutputError, match="is a folder"):
        check_output(tmp_path)
    assert check_output(tmp_path / "in.csv") is True and check_output(tmp_path / "new.json") is False


@pytest.fixture(scope="module")
def chirp_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("logs") / "chirp.csv"
    synthesize("chirp", duration=0.3, seed=2).to_csv(path)
    return path


def _must_not_run(*_args, **_kwargs):
    raise AssertionError("the work started before the outputs were checked")


@pytest.mark.parametrize("extra, message", [
    (["--out", "{log}"], "--out '.*chirp.csv' is one of the input files"),
    (["--plot", "f.xyz"], "--plot 'f.xyz': unsupported format '.xyz'; supported: .*png"),
    (["--plot", "{log}"], "--plot .* is one of the input files"),
    (["--out", "nowhere/fitted.json"], "folder 'nowhere' does not exist"),
])
def test_fit_outputs_checked_before_the_work(chirp_csv, tmp_path, monkeypatch, capsys, extra, message):
    import estimation.fitting.least_squares as least_squares

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(least_squares, "fit", _must_not_run)
    before = chirp_csv.read_bytes()
    assert main(["fit", str(chirp_csv), *[e.format(log=chirp_csv) for e in extra]]) == 2
    err = capsys.readouterr().err
    assert err.startswith("lfjc-opt: error: ") and re.search(message, err), err
    assert chirp_csv.read_bytes() == before


def test_params_file_is_an_input(tmp_path, capsys):
    Parameters().save(tmp_path / "rig.json")
    assert main(["simulate", "--params", str(tmp_path / "rig.json"), "--out", str(tmp_path / "rig.json")]) == 2
    assert "one of the input files" in capsys.readouterr().err
    Parameters.load(tmp_path / "rig.json")


def test_replacing_an_output_is_said_on_stderr(tmp_path, capsys):
    out = tmp_path / "run.mat"
    args = ["simulate", "--kind", "step", "--duration", "0.1", "--out", str(out)]
    assert main(args) == 0
    assert "replaced" not in capsys.readouterr().err
    assert main(args) == 0
    assert f"lfjc-opt: note: replaced the existing file {out}" in capsys.readouterr().err
    assert np.ptp(read_log(out).vm) > 0
    assert main([*args[:-1], str(tmp_path / "run.txt")]) == 2
    assert "supported: .csv, .mat" in capsys.readouterr().err


def test_saved_json_carries_units_and_loads(tmp_path):
    p = Parameters(Ks=150.0)
    p.save(tmp_path / "rig.json")
    data = json.loads((tmp_path / "rig.json").read_text(encoding="utf-8"))
    assert data["units"]["Ks"] == "N/m" and data["units"]["Beq2"] == "N·s/m" and data["Ks"] == 150.0
    assert Parameters.load(tmp_path / "rig.json") == p
