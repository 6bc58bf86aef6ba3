"""lfjc_opt.model."""
