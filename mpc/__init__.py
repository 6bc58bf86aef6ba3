"""Model predictive control of the IP02 + LFJC-E rig: a QP-based MPC with voltage limits
solved by OSQP, and closed-loop simulation with saturation."""
