"""One-sample discretisations of the CasADi model: RK4 with the input held over the sample."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from lfjc_opt.model import MODEL_PARAMETERS, dynamics
from lfjc_opt.validation import require_positive

__all__ = ["rk4_sample", "substeps_for"]

#: Largest RK4 substep used by default (s): keeps the smooth Coulomb term's stiff
#: dynamics (rate up to Fcoul / (M v_coulomb) ~ 4e3 1/s) well inside RK4's stability region.
MAX_SUBSTEP = 1e-4


def substeps_for(dt: float, max_substep: float = MAX_SUBSTEP) -> int:
    """Number of RK4 substeps over a sample of `dt` s so that each is at most `max_substep` s."""
    require_positive("dt", dt)
    return max(1, int(-(-dt // max_substep)))


@lru_cache(maxsize=64)
def rk4_sample(dt: float, substeps: int, input: str = "voltage", *, clamp_cart: bool = False,
               v_coulomb: float = 1e-3) -> ca.Function:
    """CasADi Function ``F(x[4], u, p[9]) -> x(t + dt)[4]``: `substeps` RK4 steps, u held.

    `dt` is the sample time (s). Built once per setting and cached.
    """
    require_positive("dt", dt)
    f = dynamics(input, clamp_cart=clamp_cart, v_coulomb=v_coulomb)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u")
    p = ca.SX.sym("p", len(MODEL_PARAMETERS))
    h = dt / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, u, p)
        k2 = f(xk + h / 2 * k1, u, p)
        k3 = f(xk + h / 2 * k2, u, p)
        k4 = f(xk + h * k3, u, p)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, u, p], [xk], ["x", "u", "p"], ["xnext"])
