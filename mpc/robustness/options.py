"""The named scenarios and the largest study, in a module of their own (no import beyond the
standard library), so that the command line's help shows them without loading the study;
:class:`mpc.robustness.scenario.Scenario` and :func:`mpc.run_robustness` use them."""

from __future__ import annotations

#: Named scenarios: load-cart step (m), run length (s), target switch period (s), input offset (V)
#: and its start (s).
SCENARIOS: dict[str, dict[str, float]] = {
    "step": {"step": 0.1, "duration": 3.0},
    "switches": {"step": 0.1, "duration": 4.0, "switch_period": 1.0},
    "disturbance": {"step": 0.1, "duration": 4.0, "disturbance": 1.0, "disturbance_time": 2.0},
}
#: Most rigs one study runs (each a closed loop per controller: 100 000 rigs of a 3 s step are
#: hours of CPU time).
MAX_RIGS = 100_000
