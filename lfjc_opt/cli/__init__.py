"""lfjc_opt.cli."""
