"""estimation.preprocessing."""
