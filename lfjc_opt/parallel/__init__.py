"""Running independent pieces of work side by side.

- `executors`: in this process, a local process pool or a Dask cluster, with the items of a
  lost worker rerun or reported (the robustness study and the cross-validation run on them).
"""
