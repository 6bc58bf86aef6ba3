"""Least-squares fits of the CasADi model to logs.

- `least_squares`: `fit`, the entry point: single or multiple shooting, or the prediction objective.
- `settings`: the names and options a fit accepts, and their checks; `options`: the options'
  choices, defaults and limits (what the command line's help shows).
- `problem`: the least-squares problem as one CasADi graph with exact Jacobians.
- `assembly`: the problem's layout and data from the logs and settings (windows, masks, start, bounds).
- `outcome`: the solved problem as a `FitResult` (covariances, fit %, checks, notes).
- `linear_rollout`: the exact linear rollout (no Coulomb term) and its derivatives, in numpy.
- `prediction`: the h-ahead prediction windows: the objective and the metric.
- `solver`: the constrained Gauss-Newton / Levenberg-Marquardt solver.
"""
