"""Whole-chain workflows that use both `estimation` and `mpc`, above them.

- `demo`: ``lfjc-opt demo``, the main job on the built-in defaults: synthetic lab logs,
  closed-form and least-squares identification, an MPC on the fitted model.
"""
