"""The sample map the nonlinear controller and the moving-horizon estimator share.

The friction law is a plug-in: the map is built from any CasADi Function ``f(x[4], u, p) ->
dx/dt[4]`` with its parameter vector p (by default :func:`lfjc_opt.model.eom.dynamics`, the
smooth Coulomb law ``Fcoul tanh(v / v_coulomb)``, and :func:`lfjc_opt.model.eom.parameter_vector`;
another law, e.g. with breakaway friction, is passed as ``f`` and ``p``). The input u is the
rig's (:class:`lfjc_opt.RigModel`): the motor voltage of a rig in SI units, or the lab's command
read as the cart force in volt units, whose masses, stiffness, damping and Coulomb forces are
then in V·s²/m, V/m, V·s/m and V. On top of it:

- an input offset: the *extended* parameter vector ``pe = [p; d]``, the model driven by
  ``u + d`` (d in V, the input's unit: the estimator's offset, the controller's disturbance input);
- the one-sample map ``F(x, u, pe)``: RK4 substeps with u held
  (:func:`lfjc_opt.model.integrate.rk4_map`, the plant's integrator), as many as
  :func:`lfjc_opt.model.integrate.substeps_for` asks with the controller's Coulomb bound for
  the largest friction the model will be given (:attr:`SampleModel.coulomb_limit`);
- the stage linearisation ``(F, dF/dx, dF/du[, dF/dθ])`` and its map over a horizon, one
  CasADi call for all stages.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from lfjc_opt.lazy import lazy_import
from lfjc_opt.model.eom import MODEL_PARAMETERS, dynamics, parameter_vector, unit_for_input
from lfjc_opt.model.integrate import CONTROLLER_COULOMB_STEP, StepTerms, rk4_map, substeps_for
from lfjc_opt.rig.parameters import Parameters
from lfjc_opt.rig.rig_model import RigModel
from mpc.control.model import NX, discretise
from mpc.errors import ModelError

ca = lazy_import("casadi")

__all__ = ["SampleModel"]


#: Name of the last entry of the extended parameter vector: the input offset (V).
INPUT_OFFSET = "input_offset"
#: The largest Coulomb force the model may be given (by an estimator, through
#: ``set_parameters``), as a multiple of the rig's larger one: it sets the RK4 substeps (the
#: smooth Coulomb term is stiff) and the estimator's upper bound on the friction.
COULOMB_MARGIN = 1.6
_COULOMB = ("Fcoul1", "Fcoul2")


def rig_model(model: Any) -> RigModel:
    """The rig of `model` with its input kind: a :class:`lfjc_opt.RigModel` (a voltage input in
    SI units, or a force input in the lab's volt units), a :class:`lfjc_opt.Parameters` (the
    motor voltage as input), or an object whose ``to_model()`` returns a RigModel or whose
    ``to_parameters()`` returns Parameters (e.g. a fit's result).

    Raises
    ------
    ModelError
        For anything else (a bare StateSpace has no friction to model).
    """
    if isinstance(model, RigModel):
        return model
    if isinstance(model, Parameters):
        return RigModel(model)
    to_model = getattr(model, "to_model", None)
    if callable(to_model):
        rig = to_model()
        if isinstance(rig, RigModel):
            return rig
    to_parameters = getattr(model, "to_parameters", None)
    if callable(to_parameters):
        params = to_parameters()
        if isinstance(params, Parameters):
            return RigModel(params)
    raise ModelError("a nonlinear model needs the rig (a RigModel, Parameters, or an object with to_model() or "
                     f"to_parameters(), e.g. a FitResult); got {type(model).__name__}")


@dataclass(frozen=True)
class SampleModel:
    """The one-sample map ``x+ = F(x, u, pe)`` of a rig, input held over `Ts`.

    Attributes
    ----------
    F : CasADi Function ``F(x[4], u, pe[n]) -> x+[4]`` (states in m, m/s; u in V: the motor
        voltage, or for a force input the cart force in the lab's volt units).
    step : one substep ``x -> x(t + Ts / substeps)`` of the same signature: F is `step`
        applied `substeps` times.
    pe : (n,) nominal extended parameters ``[p; input offset]`` (offset 0).
    names : (n,) names of pe's entries (the model's parameters, then ``INPUT_OFFSET``).
    Ts : sample time (s).
    substeps : RK4 substeps per sample (1 for the exact linear map, whose step is F).
    coulomb_limit : the largest Coulomb force (N; V for a force input) the map was built for
        (the stability of its substeps): larger values given to a controller are clipped to it.
    params : the rig (SI units for a voltage input, volt units for a force input).
    input : the input kind u means (``"voltage"`` or ``"force"``, ``lfjc_opt.model.eom.INPUT_KINDS``).
    """

    F: ca.Function
    step: ca.Function
    pe: np.ndarray
    names: tuple[str, ...]
    Ts: float
    substeps: int
    coulomb_limit: float
    params: Parameters
    input: str = "voltage"

    @classmethod
    def of_rig(cls, model: Any, Ts: float, *, f: ca.Function | None = None, p: Sequence[float] | None = None,
               names: Sequence[str] | None = None, substeps: int | None = None,
               coulomb_limit: float | None = None) -> "SampleModel":
        """The RK4 sample map of the rig `model` (``rig_model``: its input kind) at `Ts` (s).

        `f`, `p` and `names` replace the friction law (default: the rig's smooth Coulomb model
        at its ``v_coulomb``, :func:`lfjc_opt.model.eom.parameter_vector` and
        ``MODEL_PARAMETERS``; give all three for another law). The substep rule covers Coulomb
        forces up to `coulomb_limit` with the controller's bound ``CONTROLLER_COULOMB_STEP``.

        Parameters
        ----------
        model
            The rig: a :class:`lfjc_opt.RigModel`, a :class:`lfjc_opt.Parameters` (the motor
            voltage as input), or an object with ``to_model()`` or ``to_parameters()`` (e.g. a
            fit's result).
        Ts
            Sample time (s), the input held over it.
        f
            The continuous model, a CasADi Function ``f(x[4], u, p[n]) -> dx/dt[4]`` (states
            in m, m/s; u in V or, for a force input, volt units); None: the rig's.
        p
            Its parameter vector (n,), in its units; only with `f`.
        names
            The n names of `p`'s entries (not ``INPUT_OFFSET``); only with `f`.
        substeps
            RK4 substeps per sample, >= 1; None: the substep rule's.
        coulomb_limit
            The largest Coulomb force (N; V for a force input) the map must integrate stably,
            at least the rig's larger one; None: ``COULOMB_MARGIN`` times the rig's larger one.

        Returns
        -------
        SampleModel
            The map, its pe the rig's (or `p`) with an input offset 0 appended.

        Raises
        ------
        ModelError
            A model that is not a rig, `f`/`p`/`names` that do not fit together (or `p` or
            `names` without `f`), a name ``INPUT_OFFSET``, bad substeps, or a `coulomb_limit`
            not finite or below the rig's Coulomb force.
        """
        rig = rig_model(model)
        params = rig.params
        if f is None:
            if p is not None or names is not None:
                raise ModelError("give p and names only with the f they belong to")
            # a stick-slip rig as the stick-slip law's smooth form (its breakaway as the Stribeck curve)
            terms = StepTerms.of(params)
            f = dynamics(rig.input, v_coulomb=params.v_coulomb, stribeck=params.friction_law == "stick-slip",
                         saturation=terms.saturation, extended=terms.extended, residual=terms.residual)
            p, names = parameter_vector(params), MODEL_PARAMETERS
        elif p is None or names is None:
            raise ModelError("a model f needs its parameter vector p and their names")
        p = np.asarray(p, dtype=float).reshape(-1)
        names = tuple(names)
        if f.n_in() != 3 or f.size_in(0) != (NX, 1) or f.size_in(1) != (1, 1) or f.size1_in(2) != p.size \
                or len(names) != p.size or f.size_out(0) != (NX, 1):
            raise ModelError(f"f must map (x[4], u, p[{p.size}]) to dx/dt[4] with {p.size} names; got "
                             f"f{tuple(f.size_in(i) for i in range(f.n_in()))} and {len(names)} names")
        if INPUT_OFFSET in names:
            raise ModelError(f"{INPUT_OFFSET!r} is the offset's name; the model's parameters may not use it")
        limit = _coulomb_limit(rig, coulomb_limit)
        # the smooth law's stiff rate (also for a stick-slip rig, which the controller models smoothly)
        stiff = dataclasses.replace(params, friction_law="smooth-coulomb", Fcoul1=max(params.Fcoul1, limit),
                                    Fcoul2=max(params.Fcoul2, limit))
        n = substeps_for(Ts, stiff, CONTROLLER_COULOMB_STEP) if substeps is None else substeps
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ModelError(f"substeps must be a positive integer, got {substeps!r}")
        fe = _with_offset(f)
        F, step = rk4_map(fe, float(Ts), int(n)), rk4_map(fe, float(Ts) / int(n), 1)
        return cls(F, step, np.append(p, 0.0), names + (INPUT_OFFSET,), float(Ts), int(n), limit, params, rig.input)

    @classmethod
    def linear(cls, model: Any, Ts: float) -> "SampleModel":
        """The exact zero-order-hold map ``Ad x + Bd (u + d)`` of the rig's linear model at `Ts`.

        Friction is left out: the parameters in pe do not act, only the offset d does; one
        substep, its `step` the map itself.

        Parameters
        ----------
        model
            The rig, as for :meth:`of_rig`.
        Ts
            Sample time (s), the input held over it.

        Returns
        -------
        SampleModel
            The map, its pe the rig's ``MODEL_PARAMETERS`` with an input offset 0 appended.

        Raises
        ------
        ModelError
            A model that is not a rig, or whose sampled linear model is not stabilisable.
        WeightError
            `Ts` not positive and finite, or too short for the model.
        """
        rig = rig_model(model)
        disc = discretise(rig, Ts)
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u")
        pe = ca.SX.sym("pe", len(MODEL_PARAMETERS) + 1)
        F = ca.Function("F", [x, u, pe], [ca.mtimes(ca.DM(disc.Ad), x) + ca.DM(disc.Bd) * (u + pe[-1])],
                        ["x", "u", "pe"], ["xnext"])
        return cls(F, F, np.append(parameter_vector(rig.params), 0.0), MODEL_PARAMETERS + (INPUT_OFFSET,), disc.Ts, 1,
                   0.0, rig.params, rig.input)

    def index(self, name: str) -> int:
        """Position of the parameter `name` in pe.

        Parameters
        ----------
        name
            One of ``names`` (a model parameter's, or ``INPUT_OFFSET``).

        Returns
        -------
        int
            Its index in pe and ``names``, 0 to n - 1.

        Raises
        ------
        ModelError
            An unknown name (the message lists them).
        """
        if name not in self.names:
            raise ModelError(f"unknown model parameter {name!r}; valid: {', '.join(self.names)}")
        return self.names.index(name)

    def clipped(self, pe: np.ndarray) -> np.ndarray:
        """`pe` with its Coulomb forces clipped to ``[0, coulomb_limit]``, in place.

        Parameters
        ----------
        pe
            Extended parameters (n,), ordered as ``names``, in their units; modified.

        Returns
        -------
        numpy.ndarray
            `pe` itself (n,), its ``Fcoul1`` and ``Fcoul2`` entries (N; V for a force input)
            within ``[0, coulomb_limit]``, the others as they were.
        """
        for name in _COULOMB:
            if name in self.names:
                i = self.names.index(name)
                pe[i] = min(max(pe[i], 0.0), self.coulomb_limit)
        return pe


def _coulomb_limit(rig: RigModel, given: float | None) -> float:
    """The largest Coulomb force (N, or V for a force input) the map must integrate stably."""
    largest = max(rig.params.Fcoul1, rig.params.Fcoul2)
    if given is None:
        return COULOMB_MARGIN * largest
    value = float(given)
    if not np.isfinite(value) or value < largest:
        unit = unit_for_input("N", rig.input)
        raise ModelError(f"coulomb_limit must be finite and at least the rig's Coulomb force {largest:g} {unit}, "
                         f"got {given!r}")
    return value


def _with_offset(f: ca.Function) -> ca.Function:
    """``fe(x, u, pe) = f(x, u + pe[-1], pe[:-1])``: the model with an input offset (V, the
    input's unit: a voltage, or a force in volt units)."""
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u")
    n = f.size1_in(2)
    pe = ca.SX.sym("pe", n + 1)
    return ca.Function("fe", [x, u, pe], [f(x, u + pe[n], pe[:n])], ["x", "u", "pe"], ["xdot"])


def stage_linearisation(model: SampleModel, theta: Sequence[int] = ()) -> ca.Function:
    """``L(x, u, pe) -> (F, A = dF/dx (4, 4), B = dF/du (4, 1)[, G = dF/dpe[θ] (4, nθ)])`` of
    the sample map of `model`; `theta` are the indices in pe of the parameters G is taken by.

    The derivatives are propagated through the substeps by the chain rule (forward
    sensitivities: ``A <- J_x A``, ``B <- J_x B + J_u``, ``G <- J_x G + J_θ``), one substep's
    expression called `substeps` times in a chain: the same values as differentiating the whole
    unrolled map, in a function a twelfth the size to compile. A substep's Jacobian
    ``[J_x, J_u, J_θ]`` is one Jacobian by ``[x; u; θ]``, taken in reverse mode: one adjoint
    sweep per state (4) instead of one forward sweep per variable (5 + nθ).
    """
    step, n = model.step, model.substeps
    x, u, p = ca.SX.sym("x", NX), ca.SX.sym("u"), ca.SX.sym("pe", step.size1_in(2))
    nth = len(theta)
    A, B, G = ca.SX.sym("A", NX, NX), ca.SX.sym("B", NX), ca.SX.sym("G", NX, nth)
    th = ca.SX.sym("theta", nth)
    where = {int(i): k for k, i in enumerate(theta)}
    pth = ca.vertcat(*[th[where[i]] if i in where else p[i] for i in range(p.numel())])
    xn = step(x, u, pth)
    # reverse mode (ad_weight 1), common subexpressions merged: 634 instead of 762 instructions
    # without θ, 810 instead of 1096 with three parameters (the Coulomb rig's); within 3e-16 relative
    J = ca.jacobian(xn, ca.vertcat(x, u, th), {"helper_options": {"ad_weight": 1.0}})
    Jx = J[:, :NX]
    sens = [ca.mtimes(Jx, A), ca.mtimes(Jx, B) + J[:, NX]] + ([ca.mtimes(Jx, G) + J[:, NX + 1:]] if nth else [])
    outs = ca.substitute([xn] + sens, [th], [p[list(where)]])
    state = [x, A, B] + ([G] if nth else [])
    substep = ca.Function("substep", state + [u, p], outs, {"cse": True})
    xm, um, pm = ca.MX.sym("x", NX), ca.MX.sym("u"), ca.MX.sym("pe", p.numel())
    start = [xm, ca.DM.eye(NX), ca.DM.zeros(NX, 1)] + ([ca.DM.zeros(NX, nth)] if nth else [])
    # a chain of calls, not a mapaccum (which stores and copies every substep's state and the
    # repeated u and pe): 0.90-0.93x the time, 5-6 kB less object code, the same values bit for bit
    out = start
    for _ in range(n):
        out = substep(*out, um, pm)
    names = ["F", "A", "B"] + (["G"] if nth else [])
    return ca.Function("L", [xm, um, pm], [ca.densify(o) for o in out], ["x", "u", "pe"], names)


def mapped(L: ca.Function, n: int, per_stage: bool = False) -> ca.Function:
    """`L` over `n` stages in one call: ``(X (4, n), U (1, n), P) -> (F (4, n), A (4, 4n),
    B (4, n)[, G (4, nθ n)])``, P (npe, 1) shared by the stages, or (npe, n) with `per_stage`."""
    Lm = L.map(n, "serial")
    X, U = ca.MX.sym("X", NX, n), ca.MX.sym("U", 1, n)
    P = ca.MX.sym("P", L.size1_in(2), n if per_stage else 1)
    return ca.Function(f"lin{n}", [X, U, P], Lm(X, U, P if per_stage else ca.repmat(P, 1, n)),
                       ["X", "U", "P"], L.name_out())
