"""mpc.robustness."""
