"""A fitted rig as a model object: what ``FitResult.model()`` returns."""

from __future__ import annotations

from typing import Any

import numpy as np

from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import dynamics, parameter_vector
from lfjc_opt.model.integrate import StepTerms
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.simulation.plant import Plant, simulate_states

ca = lazy_import("casadi")

__all__ = ["FittedModel"]


class FittedModel:
    """The fitted rig with the fit's input kind and clamping, ready to simulate and predict.

    Parameters
    ----------
    params
        The fitted rig.
    Ts
        Sample time (s) of `plant`'s one-sample map.
    input, clamped
        The model's input kind (``"voltage"`` in V or ``"force"``) and whether the IP02 cart is held.
    substeps
        RK4 substeps per sample.
    input_limit
        Force input only: the command's saturation (±, its units) that `plant` and `simulate`
        apply (`function` takes the force that acts).

    Attributes
    ----------
    plant : a :class:`lfjc_opt.simulation.plant.Plant` stepping the fitted rig by `Ts`.
    function : CasADi Function ``f(x[4], u) -> xdot[4]`` of the fitted rig (the parameters
        embedded), for simulation, linearisation or an MPC model; for the stick-slip law its
        smooth form (:func:`lfjc_opt.model.eom.dynamics` with the Stribeck level), while `plant`
        steps the exact time-stepping map.
    """

    def __init__(self, params: Parameters, Ts: float, *, input: str = "voltage", clamped: bool = False,
                 substeps: int | None = None, input_limit: float | None = None) -> None:
        self.params, self.input, self.clamped = params, input, bool(clamped)
        self.input_limit = input_limit
        self.plant = Plant(params, Ts, input=input, clamp_cart=self.clamped, substeps=substeps,
                           input_limit=input_limit if input == "force" else None)
        terms = StepTerms.of(params)
        f = dynamics(input, clamp_cart=self.clamped, v_coulomb=params.v_coulomb, coulomb=terms.coulomb,
                     stribeck=terms.stribeck, saturation=terms.saturation, extended=terms.extended,
                     residual=terms.residual)
        x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
        self.function = ca.Function("fitted", [x, u], [f(x, u, parameter_vector(params))], ["x", "u"], ["xdot"])

    @property
    def Ts(self) -> float:
        """Sample time (s) of `plant`."""
        return self.plant.Ts

    def simulate(self, t: Any, u: Any, x0: Any = None) -> np.ndarray:
        """States (N, 4) on the uniform grid `t` under `u` held per sample
        (``lfjc_opt.simulation.plant.simulate_states``).

        Parameters
        ----------
        t : array_like, shape (N,)
            Uniform sample times (s).
        u : array_like, shape (N,)
            The input of each sample (V, or the force input's units).
        x0 : array_like, shape (4,), or None
            The initial state ``[xc, x2, dxc, dx2]`` (m, m, m/s, m/s); rest when None.

        Returns
        -------
        numpy.ndarray, shape (N, 4)
            The state at each sample time.
        """
        return simulate_states(self.params, t, u, x0, input=self.input, clamp_cart=self.clamped,
                               substeps=self.plant.substeps, input_limit=self.input_limit if self.input == "force" else None)

    def __repr__(self) -> str:
        p = self.params
        return (f"FittedModel(Mc={p.Mc:.4g}, Mc2={p.Mc2:.4g}, Ks={p.Ks:.4g}, Beq1={p.Beq1:.4g}, Beq2={p.Beq2:.4g}, "
                f"Fcoul1={p.Fcoul1:.3g}, Fcoul2={p.Fcoul2:.3g}, input={self.input!r}, clamped={self.clamped}, "
                f"Ts={self.Ts:g})")
