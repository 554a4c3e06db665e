"""Performance benchmarks: scripts with JSON output, medians over repeats, baselines measured in the same run."""
