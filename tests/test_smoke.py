"""The package imports and the CLI answers."""

from lfjc_opt.cli.main import main


def test_model_command_runs(capsys):
    assert main(["model", "--json"]) == 0
    assert '"type": 1' in capsys.readouterr().out
