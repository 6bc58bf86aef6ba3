"""Monte-Carlo robustness studies.

- `study`: the controllers built on the nominal model, run on many true rigs.
- `summary`: per-rig figures, quantiles, the worst rigs; `plotting`: the study's figure.
- `executors`: where the work runs: in this process, a process pool, or a Dask cluster.
"""
