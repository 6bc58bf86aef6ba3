"""Choosing and checking a model on data it was not fitted to.

- `candidates`: the fit recipes ``--cv`` compares, by name; `options`: their names and what each is.
- `crossval`: candidate recipes compared by leave-one-run-out cross-validation (test runs and
  reference models scored apart), the fits run on an executor.
- `scores`: what a cross-validation found (`CrossValidation`) and its table.
- `validation`: a model on a held-out log: free-run fit and h-ahead prediction fit.
- `comparison`: several models on one log (MATLAB's ``compare``): fit % and overlay figure.
"""
