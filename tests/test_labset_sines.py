"""Sine runs in a lab set (``kind = "sine"``): measured as frequency-response points that refine
the set's time-domain fit (estimation.frequency.refine), from Python and ``lfjc-opt fit --set``;
a bad kind is refused naming the entry."""

import dataclasses
import json

import numpy as np
import pytest

from estimation import cross_validate, fit, measure, with_frequency_points
from estimation.frequency.refine import coulomb_damping
from lfjc_opt.cli.main import main
from lfjc_opt.io.labset import LabSetError, read_lab_set
from lfjc_opt.io.readers import write_log
from lfjc_opt.parallel.executors import InProcess
from lfjc_opt.rig.model_files import load_model
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.experiments import synthesize

HANDOUT = Parameters.handout()
#: A rig with a heavier load cart and a softer spring than the handout's (the fits start there).
TRUE = dataclasses.replace(HANDOUT, Ks=130.0, Mc2_offset=0.3)
FREE = ("Mc2", "Ks", "Beq1", "Beq2")
#: A short, noisy square wave seen by the drive cart's encoder alone: it pins the load cart's
#: mass and the spring poorly (their ratio, the load cart's resonance, least).
SQUARE = dataclasses.replace(synthesize("square", TRUE, duration=1.5, amplitude=1.0, noise=3e-4, seed=3,
                                        signal_options={"frequency": 0.5}), name="square", x2=None)
#: Sine runs around the resonance, both carts' positions.
SINES = [dataclasses.replace(synthesize("sine", TRUE, duration=3.0, amplitude=1.0, seed=10 + i,
                                        signal_options={"frequency": f}), name=f"sine {f:g} Hz")
         for i, f in enumerate((1.5, 2.5, 4.0))]
RATIO = TRUE.Ks / TRUE.Mc2


def _ratio(estimates):
    return estimates["Ks"] / estimates["Mc2"]


@pytest.fixture
def lab_file(tmp_path):
    write_log(SQUARE, tmp_path / "square.csv")
    entries = ['[[log]]\npath = "square.csv"\ncolumns = {t = "t", vm = "vm", xc = "xc"}\nrole = "train"\n']
    for i, log in enumerate(SINES):
        write_log(log, tmp_path / f"sine{i}.csv")
        entries.append(f'[[log]]\npath = "sine{i}.csv"\nname = "{log.name}"\n'
                       'columns = {t = "t", vm = "vm", xc = "xc", x2 = "x2"}\nrole = "train"\nkind = "sine"\n')
    path = tmp_path / "lab.toml"
    path.write_text(f'[rig]\nparams = "handout"\nfree = {json.dumps(list(FREE))}\n' + "".join(entries),
                    encoding="utf-8")
    return path


def test_sine_entries_are_read_apart_and_move_the_spring_to_mass_ratio_to_the_truth(lab_file):
    lab = read_lab_set(lab_file)
    assert [log.name for log in lab.train] == ["square"] and [log.name for log in lab.sines] == [s.name for s in SINES]
    alone = fit(lab.train, HANDOUT, FREE)
    refined = with_frequency_points(alone, measure(lab.sines))
    assert alone.usable and refined.usable
    assert abs(_ratio(refined.estimates) - RATIO) < 0.3 * abs(_ratio(alone.estimates) - RATIO)
    assert refined.stderr["Ks"] < alone.stderr["Ks"]  # the points add information
    assert "frequency_points" in refined.settings and any("refined by 6 frequency-response" in n for n in refined.notes)


def test_fit_set_refines_by_the_sine_entries_and_writes_the_refined_model(lab_file, tmp_path, capsys):
    out = tmp_path / "fitted.json"
    assert main(["fit", "--set", str(lab_file), "--json", "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads(out.read_text(encoding="utf-8"))
    assert abs(_ratio(printed["estimates"]) - RATIO) < 0.01 * RATIO
    assert saved["fit"]["estimates"] == pytest.approx(printed["estimates"])
    assert "frequency_points" in saved["fit"]["recipe"]
    assert load_model(str(out)).params.Ks == pytest.approx(printed["estimates"]["Ks"])  # what --params reads


def test_coulomb_friction_enters_the_points_as_its_describing_function():
    measured = measure(SINES)
    damping = coulomb_damping(measured, (0.5, 0.0))
    run = measured.sine_runs[0]
    v1 = abs(run.outputs["xc"].response) * run.amplitude * 2 * np.pi * run.frequency
    assert damping["xc"][0, 0] == pytest.approx(4 * 0.5 / (np.pi * v1)) and not np.any(damping["x2"][:, 1])


@pytest.mark.parametrize("extra, message", [
    ('kind = "chirp"\n', r"\[\[log\]\] #2 \(sine0.csv\): 'kind' must be one of time, sine, got 'chirp'"),
    ('kind = "sine"\n', r"#2 \(sine0.csv\): a sine run .* its role must be \"train\", got 'test'"),
])
def test_a_bad_kind_is_refused_naming_the_entry(tmp_path, extra, message):
    write_log(SQUARE, tmp_path / "square.csv")
    write_log(SINES[0], tmp_path / "sine0.csv")
    role = "test" if "sine" in extra else "train"
    (tmp_path / "lab.toml").write_text(
        '[[log]]\npath = "square.csv"\ncolumns = {t = "t", vm = "vm", xc = "xc"}\nrole = "train"\n'
        f'[[log]]\npath = "sine0.csv"\ncolumns = {{t = "t", vm = "vm", xc = "xc"}}\nrole = "{role}"\n' + extra,
        encoding="utf-8")
    with pytest.raises(LabSetError, match=message):
        read_lab_set(tmp_path / "lab.toml")


def test_a_set_of_sine_runs_alone_is_refused(tmp_path):
    write_log(SINES[0], tmp_path / "sine0.csv")
    (tmp_path / "lab.toml").write_text('[[log]]\npath = "sine0.csv"\ncolumns = {t = "t", vm = "vm", xc = "xc"}\n'
                                       'role = "train"\nkind = "sine"\n', encoding="utf-8")
    with pytest.raises(LabSetError, match="only sine runs to train on"):
        read_lab_set(tmp_path / "lab.toml")


def test_cross_validation_refines_every_fold_by_the_points_and_scores_the_time_runs_alone():
    other = dataclasses.replace(synthesize("square", TRUE, duration=1.5, amplitude=1.0, noise=3e-4, seed=4,
                                           signal_options={"frequency": 0.5}), name="square 2", x2=None)
    runs, candidates = [SQUARE, other], {"plain": {"free": FREE, "params": HANDOUT}}
    plain = cross_validate(runs, candidates, executor=InProcess())
    refined = cross_validate(runs, candidates, executor=InProcess(), points=measure(SINES))
    assert refined.runs == plain.runs == ("square", "square 2")  # the sine runs are never scored
    assert "frequency_points" in refined.refit.settings and "frequency_points" not in plain.refit.settings
    assert refined.scores["plain"] != plain.scores["plain"]  # each fold's fit was refined
