"""The MPC's quadratic program.

- `condensed`: the condensed QP, built once; only its vectors depend on the step's data.
- `kkt`: exact answers that one linear solve can certify (the unconstrained step, an active set).
"""
