"""`make demo`'s job, end to end: every figure and the fitted parameters are written and right,
the summary the getting-started page shows is what the demo prints, and its constrained transfer is one where the
MPC holds the limits the clipped LQR breaks."""

import re

import matplotlib
import pytest
from test_readme import ROOT, missing_lines

from lfjc_opt import Parameters
from workflows.demo import DEMO_DATA, DEMO_FIGURES, run_demo


def _readme_summary() -> list[str]:
    """The lines of the demo summary the getting-started page shows: its first ``text`` block, under ``make demo``."""
    readme = (ROOT / "docs" / "getting-started.md").read_text()
    body = re.search(r"^```text\n(.*?)^```", readme[readme.index("make demo"):], re.S | re.M).group(1)
    return [line for line in body.splitlines() if line.strip()]


def test_demo_writes_its_files_and_prints_the_readme_summary(tmp_path, capsys):
    figures = tmp_path / "figures"
    figures.mkdir()
    (figures / "fit.png").write_bytes(b"an older figure")
    matplotlib.use("svg")  # the caller's backend: the demo draws with it and leaves it set
    try:
        assert run_demo(tmp_path, figures=figures) == 0
        assert matplotlib.get_backend() == "svg"
    finally:
        matplotlib.use("Agg")
    captured = capsys.readouterr()
    out = captured.out
    for name in DEMO_DATA:
        assert (tmp_path / name).stat().st_size > 1000, name
    assert set(DEMO_FIGURES) >= {"fit.png", "mpc_vs_lqr.png"}
    for name in DEMO_FIGURES:
        assert (figures / name).stat().st_size > 1000 and not (tmp_path / name).exists(), name
    assert f"wrote to {figures}/: free_oscillation_log.png" in out
    # The file that was there is replaced, and the note says so (only that one).
    assert captured.err.count("replaced the existing file") == 1 and f"{figures / 'fit.png'}" in captured.err
    fitted = Parameters.load(tmp_path / "fitted_parameters.json")
    truth = Parameters.handout()
    assert fitted.Ks == pytest.approx(truth.Ks, rel=5e-3)
    assert fitted.Beq1 == pytest.approx(truth.Beq1, rel=2e-2)
    assert fitted.Beq2 == pytest.approx(truth.Beq2, rel=5e-2)
    assert "two peaks" in out and "all peaks" in out and "LQR (clipped)" in out
    assert "solver fallbacks: 0" in out
    # One units convention: SI, every value with its unit (no mm or µs in the printed report).
    assert " m·s " in out and " mm" not in out and "µs" not in out
    # The headline case is one where the limits bind: the clipped LQR breaks each of them (tens of
    # samples, by far), the MPC holds the hard rate limit and the soft ones within a millimetre.
    rows = {line.split()[0]: line for line in out.splitlines() if re.match(r"\s+(MPC|LQR) .* / ", line)}
    counts = {name: [int(n) for n in re.findall(r"(\d+) / ", row)] for name, row in rows.items()}
    excess = {name: [float(v) for v in re.findall(r"/ (\S+) ", row)] for name, row in rows.items()}
    assert counts["MPC"][2] == 0 and all(n >= 10 for n in counts["LQR"]), out
    assert max(excess["MPC"][:2]) < 2e-3 and excess["LQR"][1] > 0.02 and excess["LQR"][2] > 5.0, out
    # The README shows what the demo prints: every number within 1 % or two last-digit units.
    summary = _readme_summary()
    assert any(line.startswith("== 4.") for line in summary) and any("…" in line for line in summary)
    missing = missing_lines(summary, out.splitlines())
    assert not missing, "README summary lines the demo did not print:\n" + "\n".join(missing) + "\n\nprinted:\n" + out

