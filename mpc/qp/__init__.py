"""mpc.qp."""
