"""Robot models (planar and Denavit-Hartenberg chains), forward kinematics and task Jacobians."""
