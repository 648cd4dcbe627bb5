"""Rendering: the backend-neutral interface (Blender's Cycles and the raster renderer implement it)."""
