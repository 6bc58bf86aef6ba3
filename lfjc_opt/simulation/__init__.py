"""Simulation of the rig.

- `plant`: the continuous plant under a sampled, held, saturated input (`Plant`; `simulate`,
  MATLAB's ``lsim``, returning a `Log`; `simulate_states`, its true states as an array) and the
  encoder model (`Sensor`).
- `signals`: input signals for driven experiments (PRBS, chirp, square, multisine, …).
- `experiments`: synthetic lab logs (free oscillation, driven runs) with realistic sensors.
"""
