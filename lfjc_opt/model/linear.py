"""The linear state-space model, obtained from the CasADi EOM by exact differentiation."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import INPUT_UNITS, STATE_NAMES, STATE_UNITS, check_input_kind, dynamics, parameter_vector
from lfjc_opt.rig.parameters import Parameters

ca = lazy_import("casadi")

__all__ = ["StateSpace", "state_space"]


#: The encoders measure both cart positions: y = [xc, x2].
POSITION_OUTPUTS = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class StateSpace:
    """A continuous linear model ``dx/dt = A x + B u``, ``y = C x + D u``.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        (4, 4), (4, 1), (ny, 4) and (ny, 1): states ``xc, x2, dxc, dx2`` (m, m, m/s, m/s), the
        input in V (a voltage, or a force in the lab's volt units).
    input : str
        ``"voltage"`` or ``"force"``.
    state_names, state_units : tuple of str
        The states' names and units.
    output_names : tuple of str
        The outputs' names (the rows of C).
    params : Parameters or None
        The rig it was linearised from (None when built from raw matrices).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    input: str = "voltage"
    state_names: tuple[str, ...] = STATE_NAMES
    state_units: tuple[str, ...] = STATE_UNITS
    output_names: tuple[str, ...] = ("xc", "x2")
    params: Parameters | None = field(default=None, compare=False)

    @property
    def input_unit(self) -> str:
        """Unit of the input: V (the motor voltage, or a force in the lab's volt units)."""
        return INPUT_UNITS[self.input]

    def to_control(self) -> Any:
        """A ``control.StateSpace`` (needs the optional python-control package).

        Returns
        -------
        control.StateSpace
            The same A, B, C, D, with the states, input and outputs named.

        Raises
        ------
        ImportError
            When python-control is not installed.
        """
        try:
            import control  # noqa: PLC0415  (optional dependency)
        except ImportError as exc:
            raise ImportError("to_control() needs python-control: pip install control") from exc
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.state_names),
                          inputs=[self.input], outputs=list(self.output_names))


def state_space(params: Parameters | None = None, input: str = "voltage") -> StateSpace:
    """Linearise the CasADi EOM at rest (Coulomb friction off): A, B by ``casadi.jacobian``.

    Parameters
    ----------
    params
        The rig; the handout's when None.
    input
        ``"voltage"`` (u = Vm, V) or ``"force"`` (u = Fc, in the unit of the rig's forces; see
        ``lfjc_opt.model.eom``).

    Returns
    -------
    StateSpace
        With C measuring both positions (2, 4) and D = 0.

    Examples
    --------
    >>> from lfjc_opt import Parameters, state_space
    >>> model = state_space(Parameters())
    >>> model.A.shape, model.B.shape, model.C.shape
    ((4, 4), (4, 1), (2, 4))
    """
    params = Parameters.handout() if params is None else params
    check_input_kind(input)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    rhs = dynamics(input, residual=False)(x, u, parameter_vector(params, coulomb=False))
    linearise = ca.Function("linearise", [x, u], [ca.jacobian(rhs, x), ca.jacobian(rhs, u)])
    A, B = (np.array(m, dtype=float) for m in linearise(np.zeros(4), 0.0))
    return StateSpace(A, B.reshape(4, 1), POSITION_OUTPUTS.copy(), np.zeros((2, 1)), input, params=params)
