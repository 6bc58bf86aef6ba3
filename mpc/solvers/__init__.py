"""The QP solvers behind the MPC.

- `base`: the interface every backend implements, status codes, `SolveResult`.
- `daqp`: DAQP through its own API (the default); `osqp`: OSQP set up once;
  `generic`: any qpsolvers solver.
- `registry`: the backend for a solver name, and the names available.
"""
