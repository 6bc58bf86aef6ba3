"""The linear model a frequency-response comparison or figure draws of a rig, a StateSpace or a fit."""

from __future__ import annotations

from estimation.errors import FrequencyError
from estimation.results.fit_result import FitResult
from lfjc_opt.model.eom import check_input_kind
from lfjc_opt.model.linear import StateSpace, state_space
from lfjc_opt.rig.parameters import Parameters


def model_state_space(model: Parameters | StateSpace | FitResult, input: str = "voltage") -> StateSpace:
    """The linear model of `model`: a rig (linearised for `input`, ``"voltage"`` or ``"force"``),
    a `StateSpace` as is, or a usable `FitResult` (its fitted rig and its own input kind).

    Raises
    ------
    FrequencyError
        When `model` is none of these.
    """
    if isinstance(model, StateSpace):
        return model
    if isinstance(model, FitResult):
        return state_space(model.to_parameters(), input=model.input)
    if isinstance(model, Parameters):
        return state_space(model, input=check_input_kind(input))
    raise FrequencyError(f"a model must be Parameters, a StateSpace or a FitResult, got {type(model).__name__}")
