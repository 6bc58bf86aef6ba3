"""lfjc_opt.simulation."""
