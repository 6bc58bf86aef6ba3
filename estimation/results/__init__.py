"""What a fit returns, and what it promises.

- `fit_result`: `FitResult`, the estimates with their uncertainty, fit quality and the rig.
- `integrity`: the checks that make a fit usable, and its status.
- `uncertainty`: white-noise and autocorrelation-robust covariances.
- `report`: the fit report (text, HTML, JSON); `residuals`: residual analysis and the fit figure.
- `fitted`: the fitted rig as a model object; `protocol`: what the report reads of a fit.
"""
