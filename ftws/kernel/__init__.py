"""The numerical core: fault-tolerance measures, precision rules, joint grids, and the streaming engine."""
