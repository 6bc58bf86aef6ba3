"""The MPC's quadratic program.

- `condensed`: the condensed QP, built once; only its vectors depend on the step's data.
- `kkt`: exact answers that one linear solve can certify (the unconstrained step, an active
  set, corrected by a few primal-dual steps).
- `serial`: the step's matrix-vector products, on the calling thread whatever BLAS's threads.
"""
