"""The controllers.

- `controller`: `MPC`, the condensed QP solved each sample, its deadline (counted, or enforced
  in real-time mode) and fallback ladder.
- `baseline`: the discrete LQR with the MPC's weights and its clipped controller.
- `model`: the controller's model: resolved, discretised, checked, the DARE.
- `weights`: default weights, the reference state; `stats`: per-step solver statistics.
"""
