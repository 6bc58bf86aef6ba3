"""Parameter estimation for the IP02 + LFJC-E rig: closed-form free-oscillation identification
and least-squares fits of the CasADi model to whole trajectories."""
