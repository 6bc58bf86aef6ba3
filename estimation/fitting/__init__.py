"""estimation.fitting."""
