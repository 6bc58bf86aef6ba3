"""The results the determinism contract covers, computed on fixed inputs and seeds (no tests here).

`results()` returns every number and status of one small case of each kind: a fit (and the
fit that ends on its bound, whose status once followed the last bits of its path), a closed
loop of the MPC, one of the nonlinear MPC with the moving-horizon estimator on a rig whose
carts stick, a robustness table, an experiment design and a frequency fit. Run as a
script, ``python tests/determinism_cases.py OUT.json`` writes them to OUT.json (floats exactly,
as JSON writes Python floats), so that another process (other BLAS threads, another
processor's kernels) can be compared with this one.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import warnings
from typing import Any

import numpy as np

from estimation import FitWarning, design, fit
from estimation.frequency.fit import frequency_fit
from estimation.frequency.measure import measure
from lfjc_opt import Parameters, Sensor, synthesize
from lfjc_opt.parallel.executors import InProcess
from lfjc_opt.rig.sampling import box_parameters
from lfjc_opt.simulation.plant import simulate_states
from mpc import MHE, MPC, NMPC, simulate_closed_loop
from mpc.robustness.study import Scenario, run_robustness
from mpc.robustness.summary import TIMING_METRICS

HANDOUT = Parameters.handout()
TRUE = dataclasses.replace(HANDOUT, Ks=185.0, Beq1=6.2, Beq2=0.9)
FREE = ("Ks", "Beq1", "Beq2")
#: The handout's rig with Coulomb friction of 0.8 N / 1.0 N at v_coulomb 1 mm/s (the carts stick).
STICKY = dataclasses.replace(HANDOUT, Fcoul1=0.8, Fcoul2=1.0, v_coulomb=1e-3)


def _sine(frequency: float, seed: int) -> Any:
    t = np.arange(3001) / 1000.0
    u = 2.0 * np.sin(2 * np.pi * frequency * t)
    y = Sensor().measure(simulate_states(TRUE, t, u)[:, :2], TRUE, np.random.default_rng(seed))
    from lfjc_opt import Log  # noqa: PLC0415

    return Log(t=t, vm=u, xc=y[:, 0], x2=y[:, 1], name=f"sine {frequency:g} Hz")


def _fit_figures(r: Any) -> dict[str, Any]:
    return {"estimates": [r.estimates[n] for n in r.free], "stderr": [r.stderr[n] for n in r.free],
            "status": r.status, "problems": [p.code for p in r.problems], "cost": r.cost,
            "fit_percent": dict(r.fit_percent), "iterations": r.iterations}


def results() -> dict[str, Any]:
    """Every figure of the cases, by name (lists of floats, strings, ints)."""
    out: dict[str, Any] = {}
    chirp = synthesize("chirp", TRUE, duration=2.0, amplitude=3.0, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitWarning)
        out["fit"] = _fit_figures(fit(chirp, HANDOUT, FREE))
        out["fit on a bound"] = _fit_figures(fit(chirp, HANDOUT, FREE, start=dataclasses.replace(HANDOUT, Ks=0.001)))
    run = simulate_closed_loop(MPC(HANDOUT, N=20, u_max=5.0), TRUE, np.zeros(4), 0.1, 1.0, seed=3)
    out["closed loop"] = {"u": run.u.tolist(), "x": run.x.ravel().tolist(), "x_hat": run.x_hat.ravel().tolist()}
    mhe = MHE(STICKY, 0.01)
    run = simulate_closed_loop(NMPC(STICKY, N=20, du_max=1.0, x_max=0.3, deflection_max=0.02), STICKY, np.zeros(4),
                               0.05, 1.0, estimator=mhe, seed=3)
    out["nonlinear closed loop"] = {"u": run.u.tolist(), "x": run.x.ravel().tolist(),
                                    "x_hat": run.x_hat.ravel().tolist(), "parameters": mhe.parameters.tolist()}
    rigs = box_parameters(HANDOUT, {"Ks": 0.1, "Mc2": 0.1}, 3, seed=4)
    study = run_robustness(HANDOUT, rigs, Scenario.named("step", duration=1.0), executor=InProcess(), seed=5)
    out["robustness"] = {"summary": study.summary(timing=False),
                         "samples": [[s.index, s.status, {c: {k: v for k, v in m.items() if k not in TIMING_METRICS}
                                                          for c, m in s.metrics.items()}] for s in study.samples]}
    d = design(HANDOUT, FREE, duration=2.0, hold=0.05)
    out["design"] = {"vm": d.vm.tolist(), "stderr": [d.stderr[n] for n in FREE], "status": d.status}
    ff = frequency_fit(measure([_sine(f, k) for k, f in enumerate((1.5, 3.0, 6.0))]).points, HANDOUT, FREE)
    out["frequency fit"] = {"estimates": [ff.estimates[n] for n in FREE], "stderr": [ff.stderr[n] for n in FREE],
                            "status": ff.status}
    return json.loads(json.dumps(out))        # the same plain types as a file read back


if __name__ == "__main__":
    with open(sys.argv[1], "w", encoding="utf-8") as fh:
        json.dump(results(), fh)
