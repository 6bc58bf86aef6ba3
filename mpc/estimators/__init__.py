"""State estimators for the controllers.

- `kalman`: the steady-state Kalman filter (velocities, optionally an input disturbance).
"""
