"""Nonlinear MPC on the rig's friction model, by real-time iteration.

- `sample_model`: the one-sample map of any CasADi model ``f(x, u, p)`` (the friction law is a
  plug-in) with an input offset, and its stage linearisation.
- `condensing`: the model linearised along a trajectory and condensed, as one Function.
- `codegen`: CasADi functions compiled to C once and cached; preallocated calls.
- `rti_qp`: the QP of one iteration, handed to DAQP; `rti`: `NMPC`, the controller.
- `reference`: the same nonlinear program solved to convergence by IPOPT.
"""
