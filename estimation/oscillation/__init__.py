"""estimation.oscillation."""
