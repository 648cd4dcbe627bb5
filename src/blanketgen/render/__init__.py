"""Rendering: the backend-neutral interface (Blender Cycles implements it)."""
