"""estimation.selection."""
