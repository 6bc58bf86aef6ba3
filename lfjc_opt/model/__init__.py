"""The plant's model: the two-mass equations of motion written once in CasADi symbols.

- `eom`: the EOM ``dx/dt = f(x, u, p)``, input kinds, parameter vector, names and units.
- `linear`: the linear state space (A, B by exact differentiation of the EOM).
- `discretise`: exact zero-order-hold discretisation.
- `integrate`: one-sample maps with the input held, for simulation and fits: RK4 of the EOM, and
  the stick-slip law's time-stepping step; `sample_step` picks a rig's.
- `codegen`: CasADi functions compiled to C once and cached on disk; preallocated calls.
"""
