"""estimation.frequency."""
