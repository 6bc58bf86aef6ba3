"""The choices, defaults and limits of a fit's options, in a module of their own (no import
beyond the standard library), so that the command line's parsers show them without loading
the fit's machinery; :mod:`estimation.fitting.settings`, :mod:`estimation.fitting.prediction`
and :mod:`estimation.fitting.least_squares` check and use them."""

from __future__ import annotations

#: What a fit does with stops (:mod:`estimation.preprocessing.stops`): fit every sample, or
#: find them and leave them out.
STOP_HANDLING = ("keep", "detect")
#: What the logs record: a driven run, or a free oscillation.
EXPERIMENT_KINDS = ("driven", "free-oscillation")
#: Single shooting, or multiple shooting over segments.
SHOOTING_METHODS = ("single", "multiple")
#: Simulated outputs against the log, or prediction windows started at the measured states.
OBJECTIVES = ("simulation", "prediction")
#: Prediction windows start at the estimated velocities, or fit them.
WINDOW_VELOCITIES = ("estimated", "free")
#: How a fit weighs each log's outputs (see :func:`estimation.fitting.least_squares.fit`).
WEIGHTINGS = ("noise", "motion")
#: Prediction horizon of the "0.2 s-ahead prediction fit" (s).
PREDICTION_HORIZON = 0.2
#: Time between the starts of consecutive prediction windows (s).
WINDOW_SPACING = 0.05
#: The stick-slip law's softness schedule: a fit is continued from smooth to sharp, each stage
#: from the last (the model is then simulated and scored exact, at 0). At 1.0 Gauss-Newton
#: converges in about ten iterations; sharper, the kinks stall its predicted-decrease test and
#: a stage ends on a plateau. Measured: on the real runs the estimates move by under 2.5
#: standard errors from 1.0 to 0.3, under 0.4 from 0.3 to 0.1; on synthetic stick-slip runs a
#: fit that stops at 0.3 misses the breakaway excess by 7-12 %, one that goes to 0.03 by 1-4 %.
STICK_SOFTNESS = (1.0, 0.1, 0.03)
#: The breakaway excesses above Coulomb: a fit that frees them besides an earlier fit of the same
#: recipe starts from it (the excesses at their start, the earlier model) at the softness
#: schedule's second stage.
EXCESSES = ("dFstatic1", "dFstatic2")
#: Most starts one fit may try.
MAX_STARTS = 20
