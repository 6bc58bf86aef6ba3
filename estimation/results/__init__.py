"""What a fit returns, and what it promises.

- `record`: `FitRecord`, what a fit found: estimates, uncertainty, checks, fit quality.
- `fit_result`: `FitResult`, the record with the fitted model (simulate, predict, sample).
- `integrity`: the checks that make a fit usable, and its status.
- `uncertainty`: white-noise and autocorrelation-robust covariances.
- `report`: the fit report (text, HTML, JSON); `residuals`: residual analysis and the fit figure.
- `fitted`: the fitted rig as a model object.
"""
