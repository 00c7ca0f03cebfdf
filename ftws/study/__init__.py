"""Reproductions of published studies: the planar fault-tolerance study of Ben-Gharbia et al. (2014)."""
