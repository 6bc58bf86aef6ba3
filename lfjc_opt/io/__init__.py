"""lfjc_opt.io."""
