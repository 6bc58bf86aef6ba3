"""The choices of a design's options, in a module of their own (no import beyond the standard
library), so that the command line's help shows them without loading the design's machinery;
:mod:`estimation.experiment_design.fisher` and :mod:`estimation.experiment_design.optimal`
check them."""

from __future__ import annotations

from typing import Any

#: Optimality criteria: D (log det F), A (trace F⁻¹), E (smallest eigenvalue of F).
CRITERIA = ("D", "A", "E")
#: Input parametrisations: piecewise constant over holds, or a multisine.
PARAMETRISATIONS = ("holds", "multisine")
#: Each standard input in the settings a user would try, by label: (kind, the generator's options,
#: :func:`estimation.experiment_design.excitation.scaled_input`'s). ``lfjc-opt design --compare``
#: and the design benchmark compare a design with all of them.
STANDARD_VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "PRBS 20 ms": ("prbs", {"hold": 0.02, "seed": 1}), "PRBS 50 ms": ("prbs", {"hold": 0.05, "seed": 1}),
    "chirp 0.2-10 Hz": ("chirp", {"f0": 0.2, "f1": 10.0}), "chirp 1-10 Hz": ("chirp", {"f0": 1.0, "f1": 10.0}),
    "square 0.5 Hz": ("square", {"frequency": 0.5}), "square 2 Hz": ("square", {"frequency": 2.0}),
    "square 3.3 Hz": ("square", {"frequency": 3.3}),
}
