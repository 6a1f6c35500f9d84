"""Floor 4, pipeline: case files, the solver registry, runs, sweeps and the workflow."""
