"""The fit report: a table of estimates with units and intervals, fit quality, stop reason.

The same rows feed ``print(result)``, the CLI's text output, the JSON (`report_dict`) and the
notebook display (`format_html`).
"""

from __future__ import annotations

import html
import math
from typing import Any

from estimation.results.integrity import UPPER_BOUNDARIES, one_sided
from estimation.results.record import FitRecord
from estimation.results.uncertainty import MAX_BANDWIDTH_FRACTION

#: What the fit % measures.
FIT_METRIC = "fit = 100 (1 - |y - ŷ| / |y - mean(y)|), the normalised RMS error fit (100 % is perfect)"
#: What the report's cost, sigma² and rel % are.
LEGEND = ("cost = ½ Σ (residual / noise level)² over the fitted samples; sigma² = 2 cost / (residuals - unknowns), "
          "about 1 when the residuals are the sensors' noise; rel % = robust se / |estimate|")
#: An estimate within this fraction of its scale (start value, standard errors) of 0 has no relative error.
_NEAR_ZERO = 1e-6


def _relative_percent(value: float, stderr: float, robust: float, start: float) -> float | None:
    """``100 robust / |value|``, or None when `value` is 0 within :data:`_NEAR_ZERO` of its scale
    (an estimate on a bound at 0: a relative error would be a meaningless 1e20 %)."""
    scale = max((abs(v) for v in (start, stderr, robust) if math.isfinite(v)), default=0.0)
    if abs(value) <= _NEAR_ZERO * scale or value == 0.0:
        return None
    return 100.0 * robust / abs(value)


def report_rows(result: FitRecord) -> list[dict[str, Any]]:
    """One dict per free parameter of `result`: name, estimate, unit, stderr, ci95,
    robust_stderr, robust_ci95, relative_percent (robust stderr / |estimate|; None for an estimate
    at 0), bound_hit, start. An estimate on a bound has one-sided intervals
    (:func:`estimation.results.integrity.one_sided`: at bound 0, ``[0, at most]``), and so has a
    saturation whose interval reaches the largest command (``[at least, inf)``: the data show
    none below it)."""
    units = result.units
    rows = []
    for n in result.free:
        value, robust = result.estimates[n], result.robust_stderr.get(n, math.nan)
        start = result.start.get(n, math.nan)
        ci, robust_ci = result.ci95[n], result.robust_ci95.get(n, (math.nan, math.nan))
        lo, hi = result.bounds.get(n, (-math.inf, math.inf))
        if n in UPPER_BOUNDARIES and max(ci[1], robust_ci[1]) >= hi:  # consistent with none below the bound
            ci, robust_ci = one_sided(hi, result.stderr[n], lo, hi), one_sided(hi, robust, lo, hi)
            ci, robust_ci = (min(ci[0], value), ci[1]), (min(robust_ci[0], value), robust_ci[1])
        elif n in result.bound_hits:
            ci, robust_ci = one_sided(value, result.stderr[n], lo, hi), one_sided(value, robust, lo, hi)
        rows.append({"name": n, "estimate": value, "unit": units[n], "stderr": result.stderr[n],
                     "ci95": list(ci), "robust_stderr": robust, "robust_ci95": list(robust_ci),
                     "relative_percent": _relative_percent(value, result.stderr[n], robust, start),
                     "bound_hit": n in result.bound_hits, "start": start})
    return rows


def _relative_text(percent: float | None) -> str:
    """The rel % cell: two decimals, three significant digits from 100 %, "—" for an estimate at 0."""
    if percent is None:
        return "—"
    return f"{percent:.2f}" if percent < 100.0 else f"{percent:.3g}"


def _warnings(result: FitRecord, cli: bool = False) -> list[str]:
    lines = []
    if not result.usable:
        lines.append(f"UNUSABLE FIT (status {result.status}): {result.why_unusable()}")
    poor = [f"{k} {v:.1f} %" for k, v in result.fit_percent.items() if not v >= 90.0]
    if result.usable and poor:
        lines.append(f"warning: a modest fit ({', '.join(poor)}): check the model and the excitation")
    if result.usable and any(result.robust_stderr[n] > 3 * result.stderr[n] for n in result.free):
        lines.append("warning: the residuals are correlated (model error or coloured noise); "
                     "quote the robust intervals, not the white-noise ones")
    if result.usable and any(L >= int(MAX_BANDWIDTH_FRACTION * log.n) for L, log in zip(result.bandwidths, result.logs)):
        lines.append("warning: the residuals stay correlated over a quarter of a log: even the robust intervals "
                     "may be too narrow; compare fits of separate runs (cross-validation)")
    return lines + [f"note: {getattr(n, 'cli', n) if cli else n}" for n in result.notes]


def _digits(value: float, spread: float) -> int:
    """Significant digits that show `value` to a tenth of `spread` (3 to 10)."""
    if not (math.isfinite(value) and math.isfinite(spread)) or value == 0 or spread <= 0:
        return 6
    return int(min(max(math.ceil(math.log10(abs(value) / spread)) + 2, 3), 10))


def format_report(result: FitRecord, cli: bool = False) -> str:
    """The text report of `result` (what ``print(result)`` shows); `cli`: the command line's, whose
    notes name its options instead of the Python keywords (:class:`estimation.results.integrity.Note`)."""
    head = f"{'parameter':<9} {'estimate':>13} {'unit':<8} {'std err':>9} {'95 % interval (white)':>29} " \
           f"{'robust se':>9} {'95 % interval (robust)':>29} {'rel %':>6}  bound"
    limit = "" if result.input_limit is None else f", input saturating at ±{result.input_limit:g}"
    law = result.settings.get("friction_law", "smooth-coulomb")
    friction = "" if law == "smooth-coulomb" else f", {law} friction"
    lines = [f"Fit of the two-mass model ({result.input} input{limit}{friction}, {result.shooting} shooting, "
             f"{len(result.logs)} log(s), {'clamped' if result.clamped else 'both carts free'})", head,
             "-" * len(head)]
    for row in report_rows(result):
        d = _digits(row["estimate"], min(row["stderr"], row["robust_stderr"]))
        white, robust = (f"[{lo:.{d}g}, {hi:.{d}g}]" if math.isfinite(hi) else f"[{lo:.{d}g}, ∞)"
                         for lo, hi in (row["ci95"], row["robust_ci95"]))
        lines.append(f"{row['name']:<9} {row['estimate']:>13.{d}g} {row['unit']:<8} {row['stderr']:>9.3g} "
                     f"{white:>29} {row['robust_stderr']:>9.3g} {robust:>29} "
                     f"{_relative_text(row['relative_percent']):>6}  {'HIT' if row['bound_hit'] else '-'}")
    if not result.free:
        lines.append("(no free parameters)")
    ranges = _ranges(result)
    if ranges:
        lines.append("ranges: " + ", ".join(ranges))
    lines += prior_lines(result)
    lines.append("fit: " + ", ".join(f"{k} {v:.2f} %" for k, v in result.fit_percent.items())
                 + f"   ({FIT_METRIC})")
    lines.append(f"cost {result.cost:.6g}, sigma² {result.sigma2:.4g}, {result.iterations} iterations, "
                 f"{result.seconds:.2f} s, solver stop: {result.solver_status}; status: {result.status}")
    lines.append(f"({LEGEND})")
    return "\n".join(lines + _warnings(result, cli))


def prior_shifts(result: FitRecord) -> dict[str, float]:
    """Per parameter with a prior in the fit `result`, how far the data moved it:
    ``(posterior - prior mean) / prior sd``."""
    return {n: (result.estimates[n] - mean) / sd for n, (mean, sd) in result.prior.items()}


def prior_lines(result: FitRecord) -> list[str]:
    """The report's lines on the prior of the MAP fit `result`: per parameter the prior (mean ±
    sd), the posterior (estimate ± robust se) and the shift in prior sigmas; none without a prior."""
    if not result.prior:
        return []
    shifts = prior_shifts(result)
    named = result.settings.get("prior")
    what = named if named is not None else "of the residual force (at 0)"
    lines = [f"prior {what} (Gaussian; the estimates are the posterior's, their intervals include it):"]
    for n, (mean, sd) in result.prior.items():
        se = result.robust_stderr.get(n, math.nan)
        lines.append(f"  {n:<9} prior {mean:.6g} ± {sd:.3g} -> posterior {result.estimates[n]:.6g} ± {se:.3g} "
                     f"{result.units[n]}: moved {shifts[n]:+.2f} prior sd")
    return lines


def _ranges(result: FitRecord) -> list[str]:
    """The bounds of the free parameters whose range is not simply non-negative (a spring zero,
    an input offset, a Stribeck velocity, a bounded fit), each with its unit."""
    out = []
    for name, (lo, hi) in result.bounds.items():
        if lo < 0.0 or math.isfinite(hi):
            upper = f"{hi:.6g}]" if math.isfinite(hi) else "∞)"
            out.append(f"{name} [{lo:.6g}, {upper} {result.units[name]}")
    return out


def format_html(result: FitRecord) -> str:
    """The report of `result` as an HTML table (a notebook's display of a FitRecord)."""
    cells = "".join(
        f"<tr><td>{html.escape(r['name'])}</td><td>{r['estimate']:.6g}</td><td>{html.escape(r['unit'])}</td>"
        f"<td>{r['stderr']:.3g}</td><td>[{r['ci95'][0]:.6g}, {r['ci95'][1]:.6g}]</td><td>{r['robust_stderr']:.3g}</td>"
        f"<td>[{r['robust_ci95'][0]:.6g}, {r['robust_ci95'][1]:.6g}]</td><td>{_relative_text(r['relative_percent'])}</td>"
        f"<td>{'HIT' if r['bound_hit'] else ''}</td></tr>" for r in report_rows(result))
    head = "".join(f"<th>{h}</th>" for h in ("parameter", "estimate", "unit", "std err", "95 % (white)",
                                             "robust se", "95 % (robust)", "rel %", "bound"))
    fits = ", ".join(f"{html.escape(k)} {v:.2f} %" for k, v in result.fit_percent.items())
    notes = "".join(f"<p><b>{html.escape(w)}</b></p>" for w in _warnings(result))
    return (f"<div><p>FitRecord: status <b>{html.escape(result.status)}</b>, {result.iterations} iterations, "
            f"cost {result.cost:.6g}</p><table><tr>{head}</tr>{cells}</table>"
            f"<p>fit: {fits} <small>({html.escape(FIT_METRIC)})</small></p>"
            f"<p><small>{html.escape(LEGEND)}</small></p>{notes}</div>")


def report_dict(result: FitRecord, cli: bool = False) -> dict[str, Any]:
    """The JSON form of the report of `result`: the table (`parameters`), the per-name estimates, stderr,
    ci95 and their robust versions, fit_percent, cost, iterations, status, solver_status,
    usable, problems, notes, warnings, ``covariance`` (the robust one: what sampling and
    robustness studies should use) and ``white_covariance``, units, the input kind and limit,
    and the base rig; `cli` as in :func:`format_report`."""
    return {"parameters": report_rows(result), "estimates": dict(result.estimates), "stderr": dict(result.stderr),
            "ci95": {k: list(v) for k, v in result.ci95.items()},
            "robust_stderr": dict(result.robust_stderr),
            "robust_ci95": {k: list(v) for k, v in result.robust_ci95.items()},
            "fit_percent": dict(result.fit_percent), "fit_metric": FIT_METRIC, "fit_floor": result.fit_floor,
            "status": result.status, "solver_status": result.solver_status, "usable": result.usable,
            "converged": result.converged, "problems": [{"code": p.code, "message": p.message} for p in result.problems],
            "notes": [getattr(n, "cli", n) if cli else str(n) for n in result.notes], "warnings": _warnings(result, cli),
            "iterations": result.iterations, "seconds": result.seconds, "cost": result.cost, "sigma2": result.sigma2,
            "legend": LEGEND,
            "rms": dict(result.rms), "correlation": result.correlation.tolist(),
            "covariance": result.robust_covariance.tolist(), "white_covariance": result.white_covariance.tolist(),
            "bandwidths": list(result.bandwidths), "units": result.units, "input": result.input,
            "input_limit": result.input_limit,
            "clamped": result.clamped, "shooting": result.shooting, "base_params": result.params.to_dict(),
            "settings": dict(result.settings), "stops": [s.to_dict() for s in result.stops], "left_out": result.left_out,
            "prior": {n: {"mean": m, "sd": sd, "shift": prior_shifts(result)[n]} for n, (m, sd) in result.prior.items()}}
