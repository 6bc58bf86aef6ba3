"""The real rig's sine sweep (../shared/data/real/mte360-two-cart/2-6: 0.5 … 20 Hz, 8 s each,
velocities only) against the lab group's model (see tests/test_estimation_real.py).

Cart 2's encoder never moves at 8 and 12 Hz, so dx2 is unresolved there; the lab's model with
its Coulomb friction, simulated on the runs' inputs, explains the points better than its
transfer function; a linear fit cannot explain them (friction), and says so.
"""

import warnings

import pytest

from estimation import FitWarning
from estimation.errors import FrequencyError
from estimation.frequency.compare import compare, simulated_measurement
from estimation.frequency.fit import frequency_fit
from estimation.frequency.measure import measure
from lfjc_opt import preset
from lfjc_opt.io.matlog import load_mat

LAB = preset("lab").params  # the lab group's model: a force input in volt units
VELOCITIES = {"columns": {"vm": "u", "dxc": "v1", "dx2": "v2"}, "units": {"dxc": "mm/s", "dx2": "mm/s"}}


def _sweep(real_data, **mapping):
    paths = sorted((real_data / "2-6").glob("*.mat"))
    if len(paths) != 14:
        pytest.skip(f"expected the 14 runs of 2-6 in {real_data}, found {len(paths)}")
    return [load_mat(p, **(mapping or VELOCITIES)) for p in paths]


def test_real_sweep_against_the_labs_model(real_data):
    logs = _sweep(real_data)
    m = measure(logs)
    runs = {round(r.frequency, 3): r for r in m.sine_runs}
    assert sorted(runs) == [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 8.0, 12.0, 16.0, 20.0]
    assert all("dxc" in r.outputs and r.periods >= 2 and 0 <= r.transient < 8 for r in runs.values())
    assert "constant" in runs[8.0].unresolved["dx2"] and "constant" in runs[12.0].unresolved["dx2"]
    assert m.points["dxc"].frequency.size == 14 and m.points["dx2"].frequency.size == 10
    linear = compare(m.points, {"lab": LAB}, input="force")["lab"]
    simulated = simulated_measurement(LAB, logs, m, "force", substeps=2)
    nonlinear = compare(m.points, {"lab": LAB}, input="force", simulated={"lab": simulated})["lab"]
    assert nonlinear.n_points == linear.n_points == 24
    assert nonlinear.gain_rms_db < linear.gain_rms_db
    assert linear.chi2 > 100  # neither is within the points' uncertainty
    with pytest.warns(FitWarning, match="misses the points"):
        fitted = frequency_fit(m.points, LAB, ("Mc", "Mc2", "Ks", "Beq1", "Beq2"), input="force")
    # the same checks as a time-domain fit: Mc2 is not determined by the points, and the model misses them
    assert fitted.status == "unidentifiable" and {p.code for p in fitted.problems} == {"unidentifiable", "poor_fit"}


def test_real_velocities_mapped_as_positions_are_caught(real_data):
    logs = _sweep(real_data, columns={"vm": "u", "xc": "v1", "x2": "v2"}, units={"xc": "mm", "x2": "mm"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = measure(logs)
    with pytest.raises(FrequencyError, match="velocity logged as xc"):
        compare(m.points, {"lab": LAB}, input="force")
