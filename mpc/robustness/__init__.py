"""Monte-Carlo robustness studies.

- `study`: the controllers built on the nominal model, run on many true rigs.
- `scenario`: what every rig is asked to do (a step, target switches, an input disturbance).
- `summary`: per-rig figures, quantiles, the worst rigs; `plotting`: the study's figure.
- `executors`: where the work runs: in this process, a process pool, or a Dask cluster.
"""
