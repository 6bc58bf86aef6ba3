"""mpc.cli."""
