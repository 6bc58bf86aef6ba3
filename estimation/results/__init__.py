"""estimation.results."""
