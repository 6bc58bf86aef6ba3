"""State estimators for the controllers.

- `kalman`: the steady-state Kalman filter (velocities, optionally an input disturbance).
- `mhe`: moving-horizon estimation of the state and of drifting parameters on the friction
  model; `window`: its window pass (the linearised model, a Kalman filter and RTS smoother).
"""
