"""Lab sets: a rig's recordings in one TOML file (lfjc_opt.io.labset), read with every entry
checked, and fitted in one prediction fit from Python and ``lfjc-opt fit --set``, velocity-only
logs (with an unknown initial spring deflection of their own) beside position logs."""

import dataclasses
import json

import numpy as np
import pytest
from test_estimation_common import HANDOUT, TRUE, driven

from estimation import fit
from lfjc_opt.cli.main import main
from lfjc_opt.io.labset import LabSetError, read_lab_set
from lfjc_opt.io.readers import write_log

#: A short run of the true rig, and a later stretch of another as a velocity-only log: its
#: rebuilt positions start at 0, its spring does not (the deflection at 0.7 s is unknown to the fit).
POSITIONS = dataclasses.replace(driven(21, duration=2.0), name="pos")
_LATER = driven(22, duration=2.5).trim(0.7, None)
VELOCITIES = dataclasses.replace(_LATER, name="vel", xc=None, x2=None, dxc=np.gradient(_LATER.xc, _LATER.Ts),
                                 dx2=np.gradient(_LATER.x2, _LATER.Ts))


def _write_set(folder, entries, rig=""):
    text = rig + "".join("[[log]]\n" + "".join(f"{k} = {v}\n" for k, v in e.items()) for e in entries)
    path = folder / "lab.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture
def lab_files(tmp_path):
    write_log(POSITIONS, tmp_path / "pos.csv")
    write_log(VELOCITIES, tmp_path / "vel.csv")
    return tmp_path


POS = {"path": '"pos.csv"', "columns": '{t = "t", vm = "vm", xc = "xc", x2 = "x2"}', "role": '"train"'}
VEL = {"path": '"vel.csv"', "columns": '{t = "t", vm = "vm", dxc = "dxc", dx2 = "dx2"}', "role": '"train"',
       "group": '"open loop"'}


def test_a_lab_set_reads_every_log_with_its_role_group_and_rig(lab_files):
    lab = read_lab_set(_write_set(lab_files, [POS, {**VEL, "role": '"test"'}],
                                  rig='[rig]\nparams = "handout"\nfree = ["Ks", "Beq2"]\n'))
    assert [e.log.name for e in lab.logs] == ["pos", "vel"] and lab.params == "handout" and lab.free == ("Ks", "Beq2")
    assert [log.name for log in lab.train] == ["pos"] and [log.name for log in lab.test] == ["vel"]
    assert lab.groups(lab.train + lab.test) == ["pos", "open loop"]
    assert lab.logs[1].log.xc is None and np.allclose(lab.logs[1].log.dxc, VELOCITIES.dxc)


@pytest.mark.parametrize("change, message", [
    ({"path": '"missing.csv"'}, r"\[\[log\]\] #2 \(missing.csv\): no such file"),
    ({"columns": '{t = "t", vm = "vm", xq = "xc"}'}, r"#2 \(vel.csv\): unknown signal\(s\) \['xq'\]"),
    ({"units": '{dxc = "mm"}'}, r"#2 \(vel.csv\): unit 'mm' does not fit 'dxc'"),
    ({"path": '"pos.csv"', "columns": POS["columns"]}, r"#2 \(pos.csv\) reads the same recording as \[\[log\]\] #1"),
    ({"role": '""'}, r"#2 \(vel.csv\): 'role' must be one of train, test, got ''"),
    ({"columns": '{t = "t", vm = "vm"}'}, r"#2 \(vel.csv\): 'columns' must name the command vm and at least one"),
    ({"columns": '{t = "t", vm = "vm", dxc = "nope"}'}, r"#2 \(vel.csv\): .*nope"),
    ({"colour": '"red"'}, r"#2: unknown key\(s\) \['colour'\]"),
])
def test_a_bad_entry_is_a_clear_error_that_names_it(lab_files, change, message):
    with pytest.raises(LabSetError, match=message):
        read_lab_set(_write_set(lab_files, [POS, {**VEL, **change}]))


def test_a_set_without_logs_to_fit_or_not_toml_is_refused(lab_files):
    with pytest.raises(LabSetError, match=r"\[rig\] free must be a list of parameter names, got 'Ks'"):
        read_lab_set(_write_set(lab_files, [POS], rig='[rig]\nfree = "Ks"\n'))
    with pytest.raises(LabSetError, match="no log with role = \"train\""):
        read_lab_set(_write_set(lab_files, [{**POS, "role": '"test"'}]))
    (lab_files / "bad.toml").write_text("[[log]\npath = 1", encoding="utf-8")
    with pytest.raises(LabSetError, match="not valid TOML"):
        read_lab_set(lab_files / "bad.toml")
    with pytest.raises(LabSetError, match="cannot read it"):
        read_lab_set(lab_files / "none.toml")


def test_velocity_only_and_position_logs_fit_together_each_velocity_log_with_its_own_deflection():
    options = dict(objective="prediction", free=("Ks", "Beq1", "Beq2"))
    both = fit([POSITIONS, VELOCITIES], HANDOUT, **options)
    assert both.usable
    assert both.estimates["Ks"] == pytest.approx(TRUE.Ks, rel=0.03)
    # the velocity log's residuals count: its own deflection found, it moves the estimates as
    # the same stretch with its positions does (and a fit that ignored the deflection would not)
    with_positions = fit([POSITIONS, dataclasses.replace(_LATER, name="vel")], HANDOUT, **options)
    alone = fit([POSITIONS], HANDOUT, **options)
    for name in ("Ks", "Beq1", "Beq2"):
        assert both.estimates[name] == pytest.approx(getattr(TRUE, name), rel=0.06), name
        assert both.estimates[name] == pytest.approx(with_positions.estimates[name], rel=0.05), name
    assert both.segments > alone.segments and both.estimates != alone.estimates


def test_fit_set_on_the_command_line_writes_the_fitted_model(lab_files, capsys):
    path = _write_set(lab_files, [POS, VEL], rig='[rig]\nparams = "handout"\nfree = ["Ks", "Beq1", "Beq2"]\n')
    out = lab_files / "fitted.json"
    assert main(["fit", "--set", str(path), "--objective", "prediction", "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    assert saved["fit"]["free"] == ["Ks", "Beq1", "Beq2"]  # the set's
    assert saved["fit"]["estimates"]["Ks"] == pytest.approx(TRUE.Ks, rel=0.03)
    assert [p.rsplit("/", 1)[-1] for p in saved["fit"]["logs"]] == ["pos.csv", "vel.csv"]
    capsys.readouterr()
    assert main(["fit", "--set", str(path), str(lab_files / "pos.csv")]) == 2
    assert "--set names the logs" in capsys.readouterr().err
    assert main(["fit", "--folds", "groups", str(lab_files / "pos.csv")]) == 2
    assert "--folds" in capsys.readouterr().err


def test_a_set_that_names_no_rig_fits_the_whole_model_from_the_lab_rig(lab_files, capsys):
    path = _write_set(lab_files, [POS, VEL])
    main(["fit", "--set", str(path), "--objective", "prediction", "--max-iter", "3"])
    text = capsys.readouterr().out
    assert "force input" in text  # the lab rig's input: the command as the cart force in volts
    table = [line.split()[0] for line in text.splitlines()[3:12] if line.split()]
    assert table[:7] == ["Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2"]  # the whole model free
