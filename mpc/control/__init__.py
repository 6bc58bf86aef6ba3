"""mpc.control."""
