"""lfjc_opt.analysis."""
