"""Floor 3, post-processing: plots (object-oriented matplotlib), weld lines, profile statistics."""
