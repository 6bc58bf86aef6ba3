"""The controllers.

- `controller`: `MPC`, the condensed QP solved each sample, its deadline (counted, or enforced
  in real-time mode) and fallback ladder.
- `fallback`: what the MPC and the NMPC (`mpc.nonlinear`) share at run time: the deadline,
  the real-time mode and its clock, the fallback ladder, the command's limits.
- `baseline`: the discrete LQR with the MPC's weights and its clipped controller.
- `model`: the controller's model: resolved, discretised, checked, the DARE, the reference's equilibrium.
- `conversion`: python-control models and model files in the rig's coordinates; a linear model
  as a rig's lumped values.
- `weights`: default weights, the reference state and targets; `stats`: per-step solver statistics.
"""
