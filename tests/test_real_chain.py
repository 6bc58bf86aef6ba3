"""The whole chain on the real rig's fitted model (../shared/data/real/): the README's lab set
fitted with the picked recipe (``fit --set docs/labsets/mte360.toml``, the ``stribeck`` candidate:
the stick-slip force model whose breakaway excesses decay over 50 mm/s, with no input limit,
known up to the largest command it saw), and the file it writes
driving the linear MPC, the NMPC with its MHE, the C export and a robustness study."""

import json
import shutil
from pathlib import Path

import pytest

from lfjc_opt.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
LAB_SET = ROOT / "docs" / "labsets" / "mte360.toml"


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    from conftest import REAL_DATA  # noqa: PLC0415

    if not REAL_DATA.is_dir():
        pytest.skip(f"real recordings not found at {REAL_DATA} (see ../shared/data/real/README.md)")
    out = tmp_path_factory.mktemp("chain") / "fitted.json"
    assert main(["fit", "--set", str(LAB_SET), "--free", "Mc,Mc2,Ks,Beq1,Beq2,Fcoul1,Fcoul2,x2_offset,dFstatic1,dFstatic2",
                 "--objective", "prediction", "--friction-law", "stick-slip", "--v-stribeck", "0.05",
                 "--out", str(out)]) == 0
    return out


def test_the_fitted_file_is_a_force_model_known_up_to_its_largest_command(fitted):
    data = json.loads(fitted.read_text())
    assert data["input"] == "force" and data["input_limit"] is None and data["friction_law"] == "stick-slip"
    assert data["v_stribeck1"] == data["v_stribeck2"] == 0.05 and data["dFstatic1"] > 0.0
    assert data["fit"]["command_peak"] == pytest.approx(7.98, abs=0.01)  # run 2-2's largest command
    # usable: the IP02 cart's Coulomb level, breakaway excess and damping trade off (poorly determined)
    assert data["fit"]["status"] in ("converged", "poorly_determined") and len(data["fit"]["logs"]) == 6


@pytest.mark.parametrize("options", [[], ["--nonlinear", "--estimator", "mhe"]])
def test_the_mpc_and_the_nmpc_with_its_mhe_drive_the_real_fit(fitted, tmp_path, capsys, options):
    out = tmp_path / "run.json"
    assert main(["mpc", "--params", str(fitted), "--N", "10", "--duration", "1", "--step", "0.02",
                 "--json", *options]) == 0
    metrics = json.loads(capsys.readouterr().out)["NMPC" if options else "MPC"]
    assert metrics["peak_voltage"] <= 7.985  # within the commands the model was fitted on
    assert metrics["iae"] < 0.7 * 0.02 * 1.0  # the load cart moves toward its 20 mm target (still: 0.02 m·s)
    assert metrics["fallbacks"] == 0 and metrics["backend_errors"] == 0
    assert not out.exists()


def test_the_export_builds_and_a_robustness_study_runs_on_the_real_fit(fitted, tmp_path, capsys):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc) to build the export")
    assert main(["export", "--params", str(fitted), "--N", "10", "--build", "--out", str(tmp_path / "c")]) == 0
    assert (tmp_path / "c" / "liblfjc_mpc.a").stat().st_size > 0
    capsys.readouterr()
    assert main(["robustness", "--fit", str(fitted), "--n", "2", "--N", "10", "--duration", "0.5",
                 "--executor", "inprocess", "--json"]) == 0
    study = json.loads(capsys.readouterr().out)
    assert study["counts"]["ok"] == 2  # both rigs drawn from the fit's covariance ran and settled or moved
    assert study["summary"]["MPC"]["iae"]["worst"] < 0.1 * 0.5  # a 0.1 m step not taken: 0.05 m·s
