"""Monte-Carlo robustness studies (run on the executors of :mod:`lfjc_opt.parallel`).

- `study`: the controllers built on the nominal model, run on many true rigs.
- `scenario`: what every rig is asked to do (a step, target switches, an input disturbance).
- `summary`: per-rig figures, quantiles, the worst rigs; `plotting`: the study's figure.
"""
