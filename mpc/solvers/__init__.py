"""mpc.solvers."""
