"""Designs: planar arms from an optimally fault-tolerant Jacobian, the catalog of named robots, robot
files, and reliability."""
