"""mpc.simulation."""
