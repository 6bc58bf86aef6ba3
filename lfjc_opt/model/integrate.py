"""One-sample maps of the CasADi model ``F(x, u, p) -> x⁺`` with the input held over the sample.

- :func:`rk4_sample`: RK4 substeps of the continuous EOM (:func:`lfjc_opt.model.eom.dynamics`):
  the viscous and smooth-coulomb laws.
- :func:`stick_slip_sample`: the stick-slip law's time-stepping step (discrete Karnopp): per
  substep h, semi-implicit Euler with the Coulomb/static friction and the damping taken
  implicitly,

      w   = v + h F / M                               (the velocity without friction)
      τ   = h g(v) / M                                (the friction's impulse bound per mass)
      v⁺  = shrink_δ(w, τ₊, τ₋) / (1 + h B / M),   x⁺ = x + h v⁺,
      shrink_δ(w, τ₊, τ₋) = w - ½ (√((w + τ₋)² + δ²τ₋²) - √((w - τ₊)² + δ²τ₊²)) - ½ (τ₊ - τ₋),

  with F the force on the cart less its friction (the residual force, a smooth function of the
  velocity, taken explicitly with it), g its Stribeck level (τ₊ forward, τ₋ backward:
  the same unless the Coulomb level differs by direction, ``dFcoul``) and B its viscous (and,
  for a voltage input, back-EMF) damping. With the softness δ = 0 the shrink is exact
  (``w - τ clip(w / τ, -1, 1)``): a cart at rest stays at rest while ``|F| <= g(0) = Fcoul +
  dFstatic``, its breakaway force, and starts at the first sample past it. A stop (an end of
  the track, a bumper) is an inelastic one-sided contact: ``v⁺ <- min(v⁺, (x_max - x) / h)``.
  δ > 0 smooths both for a Gauss-Newton fit; it is an entry of ``p`` (``stick_softness``), so
  one Function serves every softness of a continuation.
- :func:`sample_step`: the one a rig's friction law asks for (:class:`StepTerms`), which every
  user of a rig takes: the plant, fits, predictions, closed-loop runs and robustness studies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

from lfjc_opt.checks import require_positive
from lfjc_opt.errors import ParameterError
from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import (
    MODEL_PARAMETERS,
    check_input_kind,
    dynamics,
    extended_forces,
    external_forces,
    friction_level,
    named,
    residual_forces,
)
from lfjc_opt.rig.parameters import (
    EXTENDED_FIELDS,
    FRICTION_LAWS,
    RESIDUAL_FIELDS,
    RESIDUAL_SCALES,
    STOP_FIELDS,
    Parameters,
)

ca = lazy_import("casadi")

#: Velocity (m/s) over which a stop's contact is smoothed per unit of softness δ.
STOP_SOFTNESS = 1e-3
#: A floor (m/s) under the smoothed absolute values: their derivative stays finite where a
#: frictionless cart is exactly at rest, and the exact step's values change by < 1e-20 m/s.
_FLOOR = 1e-12
#: Parameters whose being free (or non-zero) puts Coulomb, breakaway or Stribeck terms in the step.
COULOMB_NAMES = ("Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2", "dFcoul1", "dFcoul2")
_STRIBECK_NAMES = ("dFstatic1", "dFstatic2", "v_stribeck1", "v_stribeck2")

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
    (``sqrt(Ks (1/Mc + 1/Mc2))``, ``(Beq1 + emf_damping)/Mc``, ``Beq2/Mc2``, in 1/s; and the
    residual force's steepest slope per mass, ``sum_k |Fres{i}_{k}| e^½ / (s_k M_i)``, which
    the stick-slip step takes explicitly) and
    ``h * rate <= coulomb_step`` for ``Fstatic / (M v_coulomb)`` (the smooth law's stiff rate;
    the stick-slip law takes friction implicitly and has none): one substep at 1 kHz for the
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
        "residual force's slope rate sum |Fres| e^½ / (s M)":
            (max(math.exp(0.5) / mass * sum(abs(getattr(params, f"Fres{cart}_{k}")) / scale
                                            for k, scale in enumerate(RESIDUAL_SCALES, start=1))
                 for cart, mass in ((1, params.Mc), (2, params.Mc2))), LINEAR_STEP),
        "Coulomb rate Fstatic/(M v_coulomb)":
            (0.0 if params.friction_law == "stick-slip"
             else max(params.Fstatic1 / params.Mc, params.Fstatic2 / params.Mc2) / params.v_coulomb, coulomb_step),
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
               v_coulomb: float = 1e-3, coulomb: bool = True, stribeck: bool = False,
               saturation: bool = True, extended: bool = True, residual: bool = True) -> ca.Function:
    """CasADi Function ``F(x[4], u, p[30]) -> x(t + dt)[4]``: `substeps` RK4 steps, u held.

    `dt` is the sample time (s); `input`, `clamp_cart`, `v_coulomb`, `coulomb`, `stribeck`,
    `saturation`, `extended` and `residual` are those of :func:`lfjc_opt.model.eom.dynamics`.
    Built once per setting and cached.
    """
    require_positive("dt", dt)
    return rk4_map(dynamics(input, clamp_cart=clamp_cart, v_coulomb=v_coulomb, coulomb=coulomb, stribeck=stribeck,
                            saturation=saturation, extended=extended, residual=residual), dt, substeps)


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


def _soft_abs(z: ca.SX, soft: ca.SX) -> ca.SX:
    """``√(z² + soft² + floor²)``: |z| smoothed over `soft` (exact to 1e-12 at soft = 0)."""
    return ca.sqrt(z ** 2 + soft ** 2 + _FLOOR ** 2)


def _shrink(w: ca.SX, tau_plus: ca.SX, tau_minus: ca.SX, delta: ca.SX) -> ca.SX:
    """``w - clip(w, -τ₋, τ₊)`` smoothed by δ (see the module docstring): 0 while -τ₋ <= w <= τ₊."""
    shrunk = w - 0.5 * (_soft_abs(w + tau_minus, delta * tau_minus) - _soft_abs(w - tau_plus, delta * tau_plus))
    return shrunk if tau_plus is tau_minus else shrunk - 0.5 * (tau_plus - tau_minus)


@lru_cache(maxsize=64)
def stick_slip_sample(dt: float, substeps: int, input: str = "voltage", *, clamp_cart: bool = False,
                      coulomb: bool = True, stribeck: bool = False,
                      stops: tuple[bool, bool, bool, bool] = (False, False, False, False),
                      saturation: bool = True, extended: bool = True, residual: bool = True) -> ca.Function:
    """CasADi Function ``F(x[4], u, p[30]) -> x(t + dt)[4]``: `substeps` time-stepping steps of
    the stick-slip law (see the module docstring), u held.

    Parameters
    ----------
    dt
        Sample time (s).
    substeps
        Steps per sample (one at 1 kHz for the handout's and the lab's rigs: the semi-implicit
        step is stable for ``h sqrt(Ks / M) < 2``, and its spring frequency is off by
        ``(h ω)² / 24``).
    input, clamp_cart
        As :func:`lfjc_opt.model.eom.dynamics` (a clamped IP02 cart does not move).
    coulomb
        False leaves the Coulomb/static friction out (p's Fcoul and dFstatic entries ignored).
    stribeck
        The friction level falls from the breakaway ``Fcoul + dFstatic`` to Fcoul with speed
        (``exp(-(v / v_stribeck)²)``); without it the level is Fcoul and dFstatic is ignored.
    stops
        Which of ``xc_min, xc_max, x2_min, x2_max`` (p's entries, m) hold a cart: the others
        are left out of the expression.
    saturation
        Include the actuator's saturation at p's ``u_sat`` (False: ignored, left out).
    extended
        Include the extended model's terms (per-direction Coulomb levels, the cubic spring, the
        position-dependent forces: :func:`lfjc_opt.model.eom.dynamics`); False leaves them out.
    residual
        Include the residual force (``lfjc_opt.model.eom.residual_forces``, at the substep's
        starting velocity); False leaves it out.

    The softness ``p["stick_softness"]`` (δ, dimensionless) smooths the friction's clip over
    ``±δ τ`` and a stop's contact over ``δ`` × :data:`STOP_SOFTNESS`; 0 is exact.
    """
    require_positive("dt", dt)
    check_input_kind(input)
    x, u, p = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("p", len(MODEL_PARAMETERS))
    q = named(p)
    h = dt / substeps
    delta = q["stick_softness"]
    masses = (q["Mc"], q["Mc2"])
    damping = (q["Beq1"] + (q["emf_damping"] if input == "voltage" else 0), q["Beq2"])
    limits = [(q[STOP_FIELDS[2 * i]] if stops[2 * i] else None, q[STOP_FIELDS[2 * i + 1]] if stops[2 * i + 1] else None)
              for i in range(2)]
    xk = x
    for _ in range(substeps):
        forces = external_forces(xk, u, q, input, emf=False, saturate=saturation)
        if extended:
            forces = tuple(f + e for f, e in zip(forces, extended_forces(xk, q)))
        if residual:
            forces = tuple(f + r for f, r in zip(forces, residual_forces(xk, q)))
        new_v = []
        for i in range(2):
            v, M = xk[2 + i], masses[i]
            w = v + h * forces[i] / M
            if coulomb and extended:
                w = _shrink(w, h * friction_level(v, q, i + 1, stribeck, 1.0) / M,
                            h * friction_level(v, q, i + 1, stribeck, -1.0) / M, delta)
            elif coulomb:
                tau = h * friction_level(v, q, i + 1, stribeck) / M
                w = _shrink(w, tau, tau, delta)
            v_next = w / (1 + h * damping[i] / M)
            low, high = limits[i]
            soft = delta * STOP_SOFTNESS
            if high is not None:  # a smooth min(v, (x_max - x) / h): the cart stops at x_max
                cap = (high - xk[i]) / h
                v_next = 0.5 * (v_next + cap - _soft_abs(v_next - cap, soft))
            if low is not None:
                cap = (low - xk[i]) / h
                v_next = 0.5 * (v_next + cap + _soft_abs(v_next - cap, soft))
            new_v.append(v_next)
        if clamp_cart:
            new_v[0] = ca.SX(0)
        xk = ca.vertcat(xk[0] + h * new_v[0], xk[1] + h * new_v[1], new_v[0], new_v[1])
    return ca.Function("F", [x, u, p], [xk], ["x", "u", "p"], ["xnext"])


@dataclass(frozen=True)
class StepTerms:
    """What fixes the expression of a rig's one-sample map (a cache key); the values are in ``p``.

    Attributes
    ----------
    law : the friction law (:data:`lfjc_opt.rig.parameters.FRICTION_LAWS`).
    v_coulomb : the smooth-coulomb law's velocity scale (m/s).
    coulomb : whether Coulomb/static friction terms are in the step.
    stribeck : whether the breakaway excess and its Stribeck decay are.
    stops : which of ``xc_min, xc_max, x2_min, x2_max`` hold a cart (stick-slip law only).
    saturation : whether the actuator's saturation ``u_sat`` is in the step.
    extended : whether the extended model's terms are in the step (per-direction Coulomb levels,
        the cubic spring, position-dependent forces: any of them non-zero or free).
    cubic : whether the spring's cubic term ``Ks3`` acts (the model is then not linear without friction).
    residual : whether the residual force is in the step (any of its weights non-zero or free).
    """

    law: str = "smooth-coulomb"
    v_coulomb: float = 1e-3
    coulomb: bool = True
    stribeck: bool = False
    stops: tuple[bool, bool, bool, bool] = (False, False, False, False)
    saturation: bool = False
    extended: bool = False
    cubic: bool = False
    residual: bool = False

    def __post_init__(self) -> None:
        if self.law not in FRICTION_LAWS:
            raise ParameterError(f"unknown friction law {self.law!r}; valid: {', '.join(FRICTION_LAWS)}")
        if any(self.stops) and self.law != "stick-slip":
            raise ParameterError("stops act in the stick-slip law's step only")
        if self.law == "viscous" and self.coulomb:
            object.__setattr__(self, "coulomb", False)
        object.__setattr__(self, "stribeck", self.stribeck and self.coulomb)

    @classmethod
    def of(cls, params: Parameters, free: Sequence[str] = ()) -> "StepTerms":
        """The terms the rig `params` needs, and those that parameters `free` in a fit may switch on."""
        def active(names: tuple[str, ...]) -> bool:
            return any(getattr(params, n) != 0.0 or n in free for n in names)

        coulomb = params.friction_law != "viscous" and active(COULOMB_NAMES)
        stribeck = coulomb and (active(_STRIBECK_NAMES[:2]) or any(n in free for n in _STRIBECK_NAMES[2:]))
        return cls(params.friction_law, params.v_coulomb, coulomb, stribeck,
                   tuple(math.isfinite(getattr(params, n)) for n in STOP_FIELDS),
                   math.isfinite(params.u_sat) or "u_sat" in free, active(EXTENDED_FIELDS), active(("Ks3",)),
                   active(RESIDUAL_FIELDS))


def sample_step(dt: float, substeps: int, input: str, terms: StepTerms, *, clamp_cart: bool = False) -> ca.Function:
    """The one-sample map ``F(x[4], u, p[30]) -> x(t + dt)[4]`` of a rig with the step `terms`
    (:meth:`StepTerms.of`): :func:`stick_slip_sample` for the stick-slip law, else
    :func:`rk4_sample`; `substeps` per sample of `dt` s, `input` and `clamp_cart` as those."""
    if terms.law == "stick-slip":
        return stick_slip_sample(dt, substeps, input, clamp_cart=clamp_cart, coulomb=terms.coulomb,
                                 stribeck=terms.stribeck, stops=terms.stops, saturation=terms.saturation,
                                 extended=terms.extended, residual=terms.residual)
    return rk4_sample(dt, substeps, input, clamp_cart=clamp_cart, v_coulomb=terms.v_coulomb, coulomb=terms.coulomb,
                      stribeck=terms.stribeck, saturation=terms.saturation, extended=terms.extended,
                      residual=terms.residual)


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
