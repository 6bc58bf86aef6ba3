"""Choosing and checking a model on data it was not fitted to.

- `crossval`: candidate recipes compared by leave-one-run-out cross-validation.
- `validation`: a model on a held-out log: free-run fit and h-ahead prediction fit.
- `comparison`: several models on one log (MATLAB's ``compare``): fit % and overlay figure.
"""
