"""Cloth simulation: the backend-neutral interface, segment scheduling and quality checks."""
