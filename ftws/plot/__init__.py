"""Figures of every result, in one house style, saved atomically (PNG, PDF or SVG)."""
