"""estimation.cli."""
