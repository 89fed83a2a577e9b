"""SMC and super-twisting SMC tracking of time-optimal heading trajectories."""
