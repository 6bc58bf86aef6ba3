"""estimation.experiment_design."""
