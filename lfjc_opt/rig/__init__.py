"""lfjc_opt.rig."""
