"""`lucid bench ...`: throughput figures measured in one run, printed as ratios."""
