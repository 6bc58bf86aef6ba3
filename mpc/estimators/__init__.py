"""mpc.estimators."""
