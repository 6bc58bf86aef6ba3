"""The settings of a least-squares fit: the names and kinds it accepts, and their checks.

Every check raises :class:`estimation.errors.EstimationError` naming the setting, what it got
and what is valid, before any work starts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from estimation.errors import EstimationError
from estimation.fitting.options import EXPERIMENT_KINDS, OBJECTIVES, SHOOTING_METHODS, WINDOW_VELOCITIES
from lfjc_opt.checks import require_positive
from lfjc_opt.io.log import SIGNAL_COLUMNS, Log
from lfjc_opt.model.eom import check_input_kind
from lfjc_opt.rig.parameters import EXTENDED_FIELDS, RESIDUAL_FIELDS, Parameters

__all__ = ["FREE_PARAMETERS"]

#: Parameters a fit may free (force_gain and emf_damping stay fixed: with the masses free the
#: equations are invariant to the input's scale, so freeing both would leave a direction unset):
#: masses, stiffness, dampings, Coulomb levels, breakaway excesses and Stribeck velocities
#: (friction laws other than viscous), the spring zero, the input offset, the actuator's
#: saturation ``u_sat``; and the extended model's terms
#: (``lfjc_opt.rig.parameters.EXTENDED_FIELDS``: per-direction Coulomb levels, the spring's
#: cubic term, position-dependent forces), and the residual force's weights
#: (``lfjc_opt.rig.parameters.RESIDUAL_FIELDS``, each with a Gaussian prior at 0 in a fit).
FREE_PARAMETERS = ("Mc", "Mc2", "Ks", "Beq1", "Beq2", "Fcoul1", "Fcoul2", "dFstatic1", "dFstatic2",
                   "v_stribeck1", "v_stribeck2", "x2_offset", "u_offset", "u_sat") + EXTENDED_FIELDS + RESIDUAL_FIELDS
#: With the IP02 cart clamped only the load cart moves; Mc2 trades off against Ks and Beq2.
CLAMPED_PARAMETERS = ("Ks", "Beq2", "Fcoul2", "dFstatic2", "v_stribeck2")
#: A velocity-only log whose carts move less than this fraction of the time is stick-dominated:
#: it does not determine the spring and the load cart's damping (the rig's 1.0 V runs move
#: 28 % and 13 % of the time and their fits fail; 1.5 V and up move 68-100 % and converge).
MOVING_FRACTION = 0.5
#: Positions change by at least this many encoder counts between samples before they read as mm.
_COUNTS_AS_MM = 100
#: Most unknowns (parameters and free node states) a fit may have: its Gauss-Newton system is
#: dense, so 4 000 unknowns already take 0.5 GB with the continuity rows.
MAX_UNKNOWNS = 4000


def check_names(label: str, names: str | Sequence[str], valid: Sequence[str],
                error: type[EstimationError] = EstimationError, *, empty: bool = True) -> tuple[str, ...]:
    """`names` (one name or several) as a tuple, each one of `valid` and none twice; `label`
    names the argument in the message of `error`, and `empty=False` refuses an empty list."""
    names = (names,) if isinstance(names, str) else tuple(names)
    unknown = [n for n in names if n not in valid]
    if unknown or (not names and not empty):
        raise error(f"unknown parameter(s) in {label}: {unknown}; valid: {', '.join(valid)}"
                    if unknown else f"{label} must list some of: {', '.join(valid)}; got none")
    if len(set(names)) != len(names):
        raise error(f"{label} lists a name twice: {list(names)}")
    return names


def check_free(free: Sequence[str], clamped: bool, prior: bool = False) -> tuple[str, ...]:
    """The names `free` (one name or several, from :data:`FREE_PARAMETERS`) as a tuple; with
    the IP02 cart `clamped` only :data:`CLAMPED_PARAMETERS` are identifiable by the data, and
    the load cart's mass ``Mc2`` too where a `prior` states it (the free oscillation determines
    only the ratios Ks/Mc2 and Beq2/Mc2)."""
    free = check_names("free", free, FREE_PARAMETERS)
    if clamped:
        bad = [n for n in free if n not in CLAMPED_PARAMETERS and not (prior and n == "Mc2")]
        if bad:
            raise EstimationError(f"with the IP02 cart clamped {bad} cannot be identified; free any of "
                                  f"{', '.join(CLAMPED_PARAMETERS)}, and Mc2 with a prior (it sets the "
                                  "scale of Ks and Beq2, which the oscillation gives only as ratios to Mc2)")
    return free


def fitted_outputs(log: Log, outputs: Sequence[str] | None, clamped: bool) -> tuple[str, ...]:
    """The measured signals of `log` to fit: `outputs` (checked to be in the log), or all it has
    when None; only ``x2, dx2`` when `clamped`."""
    allowed = ("x2", "dx2") if clamped else SIGNAL_COLUMNS
    if outputs is None:
        chosen = tuple(n for n in log.signals if n in allowed)
    else:
        chosen = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        bad = [n for n in chosen if n not in allowed]
        if bad:
            raise EstimationError(f"unknown or unusable output(s) {bad}; valid here: {', '.join(allowed)}")
        missing = [n for n in chosen if getattr(log, n) is None]
        if missing:
            raise EstimationError(f"log {log.name!r} has no {', '.join(missing)}; it has {', '.join(log.signals)}")
    if not chosen:
        raise EstimationError(f"log {log.name!r} has none of the outputs {', '.join(allowed)}")
    return chosen


def check_settings(logs: tuple[Log, ...], experiment: str, shooting: str, input: str) -> None:
    """Reject an empty or non-Log `logs`, an unknown `experiment`, `shooting` or `input`, and a
    driven experiment whose input is zero."""
    if not logs or not all(isinstance(log, Log) for log in logs):
        raise EstimationError("fit needs one Log or a non-empty sequence of Logs")
    for name, value, valid in (("experiment", experiment, EXPERIMENT_KINDS), ("shooting", shooting, SHOOTING_METHODS)):
        if value not in valid:
            raise EstimationError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")
    check_input_kind(input)
    if experiment == "driven":
        for log in logs:
            if not np.any(log.vm != 0.0):
                raise EstimationError(f"log {log.name!r}: the input vm is zero everywhere, so a driven fit has "
                                      "nothing to identify from (for a release from rest use "
                                      "experiment='free-oscillation')")


def check_position_scale(logs: Sequence[Log], params: Parameters) -> None:
    """Refuse positions of `logs` that cannot be metres on the rig `params`: a span beyond its
    track's travel, or a smallest change between samples of more than 100 encoder counts (positions in
    mm read as m move in steps of 1000 counts).

    Raises
    ------
    EstimationError
        Naming the log, the span or step found, and the option that gives the unit.
    """
    for log in logs:
        for name, res in (("xc", params.enc_res_c), ("x2", params.enc_res_2)):
            x = getattr(log, name)
            if x is None:
                continue
            span = float(np.ptp(x))
            steps = np.abs(np.diff(x))
            steps = steps[steps > 0]
            smallest = float(steps.min()) if steps.size else 0.0
            hint = (f"are the positions in mm? Give their unit (--units {name}=mm, or read the log with "
                    f"units={{'{name}': 'mm'}})")
            if span > params.travel:
                raise EstimationError(f"log {log.name!r}: {name} spans {span:.4g} m, more than the rig's track "
                                      f"({params.travel:g} m travel): {hint}")
            if smallest > _COUNTS_AS_MM * res:
                raise EstimationError(f"log {log.name!r}: {name} never changes by less than {smallest:.4g} m between "
                                      f"samples, {smallest / res:.0f} counts of the {res:.4g} m encoder: {hint}")


def check_motion(logs: Sequence[Log], rebuilt: Sequence[bool], params: Parameters) -> None:
    """Refuse a fit of velocity-only logs only (`rebuilt`: their positions rebuilt from velocities)
    one of which has carts that move less than :data:`MOVING_FRACTION` of the time (a cart moves when its logged
    velocity is at least one count per 10 ms of the encoders of `params`): stick-dominated, it does not determine the spring and
    the load cart's damping.

    Raises
    ------
    EstimationError
        Naming the log and each cart's moving fraction.
    """
    if not all(rebuilt):  # position logs determine the spring and the damping
        return
    for log, r in zip(logs, rebuilt):
        moving = {name: float(np.mean(np.abs(v) >= res / 0.01))
                  for name, v, res in (("IP02 cart", log.dxc, params.enc_res_c), ("load cart", log.dx2, params.enc_res_2))
                  if v is not None}
        if moving and min(moving.values()) < MOVING_FRACTION:
            shares = ", ".join(f"the {k} {100 * v:.0f} %" for k, v in moving.items())
            raise EstimationError(f"log {log.name!r} is stick-dominated: its carts move {shares} of the time (under "
                                  f"{100 * MOVING_FRACTION:.0f} %), so it does not determine the spring and the load "
                                  "cart's damping; fit runs whose carts move most of the time (a larger input)")


def check_softness(softness: Sequence[float] | float | None, law: str, default: tuple[float, ...]) -> tuple[float, ...]:
    """The stick-slip softness schedule (each > 0, dimensionless; `default` when None) for the
    friction `law`; (0.0,) for the other laws, which take none.

    Raises
    ------
    EstimationError
        A schedule for another law, an empty one, or a value that is not a positive number.
    """
    if law != "stick-slip":
        if softness is not None:
            raise EstimationError(f"stick_softness is the stick-slip law's; this rig's friction law is {law!r}")
        return (0.0,)
    if softness is None:
        return tuple(default)
    values = (softness,) if isinstance(softness, (int, float)) else tuple(softness)
    if not values or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
                             for v in values):
        raise EstimationError(f"stick_softness must be positive numbers (a schedule from smooth to sharp, e.g. "
                              f"{default}), got {softness!r}")
    return tuple(float(v) for v in values)
def check_noise(noise: dict[str, float] | None, fitted: Sequence[str]) -> dict[str, float]:
    """The given noise levels `noise` (output name -> standard deviation, m or m/s), each for one
    of the `fitted` outputs and a finite number > 0 (it divides the residuals); {} when None."""
    if noise is None:
        return {}
    if not isinstance(noise, dict):
        raise EstimationError(f"noise must map output names to standard deviations, got {type(noise).__name__}")
    unknown = [k for k in noise if k not in fitted]
    if unknown:
        raise EstimationError(f"noise names {unknown}, not fitted outputs; the fit's outputs: {', '.join(fitted)}")
    return {k: require_positive(f"noise level of {k}", v, EstimationError) for k, v in noise.items()}


def check_objective(objective: str, shooting: str, velocities: str) -> None:
    """Reject an unknown `objective` or window `velocities`, multiple `shooting` with the
    prediction objective, and window velocities set for an objective without windows."""
    for name, value, valid in (("objective", objective, OBJECTIVES), ("velocities", velocities, WINDOW_VELOCITIES)):
        if value not in valid:
            raise EstimationError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")
    if objective == "prediction" and shooting != "single":
        raise EstimationError("objective='prediction' has its own windows; leave shooting='single' "
                              "(for unjoined segments use objective='simulation', shooting='multiple')")
    if velocities != "estimated" and objective != "prediction":
        raise EstimationError(f"velocities={velocities!r} sets the prediction windows' initial velocities, and "
                              f"objective={objective!r} has none: use objective='prediction' "
                              "(--objective prediction), or leave velocities out")


def check_solver(max_iter: int, tol: float, gap_tol: float) -> None:
    """Reject a `max_iter` that is not a positive integer, and a non-positive `tol` or `gap_tol`."""
    if isinstance(max_iter, bool) or int(max_iter) != max_iter or max_iter < 1:
        raise EstimationError(f"max_iter must be a positive integer, got {max_iter!r}")
    require_positive("tol", tol, EstimationError)
    require_positive("gap_tol", gap_tol, EstimationError)


def apply_bounds(bounds: dict[str, tuple[float, float]] | None, free: tuple[str, ...], theta_scale: np.ndarray,
                  w: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
    """Set `lower`, `upper` (scaled as `w`, whose first entries are the free parameters divided
    by `theta_scale`) in place from `bounds` ``{name: (lo, hi)}`` (SI) for names in `free`; the
    start must lie within them."""
    for name, pair in (bounds or {}).items():
        if name not in free:
            raise EstimationError(f"bounds names {name!r}, which is not free; free: {', '.join(free) or 'none'}")
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise EstimationError(f"bounds[{name!r}] must be a pair (lower, upper), got {pair!r}") from None
        if math.isnan(lo) or math.isnan(hi) or not lo < hi:
            raise EstimationError(f"bounds[{name!r}] = ({lo}, {hi}): need lower < upper")
        i = free.index(name)
        if not lo <= w[i] * theta_scale[i] <= hi:
            raise EstimationError(f"the start {name} = {w[i] * theta_scale[i]:.6g} lies outside its bounds ({lo}, {hi})")
        lower[i], upper[i] = lo / theta_scale[i], hi / theta_scale[i]


def check_size(n_unknowns: int, n_nodes: int, what: str) -> None:
    """Refuse, before anything is allocated, a fit of more than :data:`MAX_UNKNOWNS` unknowns
    (`n_nodes` shooting segments or prediction windows, named by `what`)."""
    if n_unknowns > MAX_UNKNOWNS:
        raise EstimationError(f"{n_nodes} {what} make {n_unknowns} unknowns, more than the {MAX_UNKNOWNS} "
                              "a dense Gauss-Newton fit can hold in memory: use longer segments "
                              "(--segment) or windows further apart (--spacing), or fit a shorter log")
