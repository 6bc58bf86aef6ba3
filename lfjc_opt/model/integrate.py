"""One-sample discretisations of the CasADi model: RK4 with the input held over the sample."""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca

from lfjc_opt.errors import ParameterError
from lfjc_opt.model.eom import dynamics
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.validation import require_positive

__all__ = ["rk4_sample", "rk4_map", "substeps_for", "MAX_SUBSTEPS", "accumulated", "piece_lengths", "MAX_PIECE",
           "LINEAR_STEP", "COULOMB_STEP", "CONTROLLER_COULOMB_STEP"]

#: RK4 substep bounds, as products of the substep and a rate of the dynamics: the linear
#: modes (oscillation and damping rates) are resolved accurately (local error ~ 0.05^5 / 120),
#: and the smooth Coulomb term's stiff rate ``Fcoul / (M v_coulomb)`` is kept well inside RK4's
#: stability limit (2.78).
LINEAR_STEP = 0.05
COULOMB_STEP = 0.5
#: The Coulomb bound of a controller's or estimator's internal model, where speed matters
#: more than the last digits: RK4 is stable on the negative real axis up to 2.785, and at 2.5
#: the held-input sample map stays within 0.02 mm of the plant's (0.5) over 0.5 s of
#: stick-slip, in 8 substeps per 10 ms sample instead of 37 on the handout's rig with 1 N of
#: friction at ``v_coulomb`` = 1 mm/s.
CONTROLLER_COULOMB_STEP = 2.5
#: Most RK4 substeps one sample may ask for: beyond it the sample time is far too long for the
#: rig's fastest rate (or a parameter is wrong), and the unrolled step would not fit in memory.
MAX_SUBSTEPS = 1000


def substeps_for(dt: float, params: Parameters, coulomb_step: float = COULOMB_STEP) -> int:
    """Number of RK4 substeps over a sample of `dt` s for the rig `params`.

    The substep h satisfies ``h * rate <= LINEAR_STEP`` for the linear rates
    (``sqrt(Ks (1/Mc + 1/Mc2))``, ``(Beq1 + emf_damping)/Mc``, ``Beq2/Mc2``, in 1/s) and
    ``h * rate <= coulomb_step`` for ``Fcoul / (M v_coulomb)``: one substep at 1 kHz for the
    handout's rig. `coulomb_step` is :data:`COULOMB_STEP` for simulation and fits,
    :data:`CONTROLLER_COULOMB_STEP` for a controller's model.

    Raises
    ------
    ParameterError
        When more than :data:`MAX_SUBSTEPS` would be needed (the message names the rate).
    """
    require_positive("dt", dt)
    require_positive("coulomb_step", coulomb_step)
    rates = {  # name: (rate in 1/s, largest h * rate)
        "spring rate sqrt(Ks (1/Mc + 1/Mc2))": (math.sqrt(params.Ks * (1.0 / params.Mc + 1.0 / params.Mc2)), LINEAR_STEP),
        "IP02 damping rate (Beq1 + emf_damping)/Mc": ((params.Beq1 + params.emf_damping) / params.Mc, LINEAR_STEP),
        "load-cart damping rate Beq2/Mc2": (params.Beq2 / params.Mc2, LINEAR_STEP),
        "Coulomb rate Fcoul/(M v_coulomb)":
            (max(params.Fcoul1 / params.Mc, params.Fcoul2 / params.Mc2) / params.v_coulomb, coulomb_step),
    }
    name = max(rates, key=lambda k: rates[k][0] / rates[k][1])
    rate, step = rates[name]
    needed = dt * rate / step
    if needed > MAX_SUBSTEPS:
        raise ParameterError(f"a sample of {dt:g} s would need {needed:.3g} RK4 substeps (at most {MAX_SUBSTEPS}) "
                             f"for the {name} = {rate:.4g} 1/s; check the rig's parameters or shorten the sample time")
    return max(1, math.ceil(needed - 1e-9))


@lru_cache(maxsize=64)
def rk4_sample(dt: float, substeps: int, input: str = "voltage", *, clamp_cart: bool = False,
               v_coulomb: float = 1e-3, coulomb: bool = True) -> ca.Function:
    """CasADi Function ``F(x[4], u, p[9]) -> x(t + dt)[4]``: `substeps` RK4 steps, u held.

    `dt` is the sample time (s); `input`, `clamp_cart`, `v_coulomb` and `coulomb` are those of
    :func:`lfjc_opt.model.eom.dynamics`. Built once per setting and cached.
    """
    require_positive("dt", dt)
    return rk4_map(dynamics(input, clamp_cart=clamp_cart, v_coulomb=v_coulomb, coulomb=coulomb), dt, substeps)


def rk4_map(f: ca.Function, dt: float, substeps: int) -> ca.Function:
    """CasADi Function ``F(x, u, p) -> x(t + dt)``: `substeps` RK4 steps of the continuous
    model ``f(x, u, p) -> dx/dt`` (any CasADi Function of that signature, e.g. with another
    friction law), the input u held over the sample of `dt` s; built from SX symbols.
    """
    require_positive("dt", dt)
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    h = dt / substeps
    xk = x
    for _ in range(substeps):
        k1 = f(xk, u, p)
        k2 = f(xk + h / 2 * k1, u, p)
        k3 = f(xk + h / 2 * k2, u, p)
        k4 = f(xk + h * k3, u, p)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, u, p], [xk], ["x", "u", "p"], ["xnext"])


#: Longest single ``mapaccum`` (steps): CasADi 3.8 takes ten times longer to build one of
#: 10 000 steps or more (0.4 s against 0.04 s at 9 999), so longer runs chain pieces.
MAX_PIECE = 5000


def piece_lengths(length: int) -> list[int]:
    """Split `length` steps into the fewest pieces of at most :data:`MAX_PIECE`, of (nearly)
    equal lengths so that at most two distinct ``mapaccum`` Functions are built."""
    pieces = max(1, -(-length // MAX_PIECE))
    return [length // pieces + (i < length % pieces) for i in range(pieces)]


@lru_cache(maxsize=64)
def accumulated(step: ca.Function, n: int) -> ca.Function:
    """`step` chained over `n` samples by ``mapaccum`` (built once per step and length)."""
    return step.mapaccum(n)
