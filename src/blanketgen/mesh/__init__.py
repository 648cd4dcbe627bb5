"""Geometry of triangle and quad meshes given as (vertices, faces) arrays: inside tests,
closest points, rays, normals, grids and their subdivision. Pure numpy and scipy, no
engine: every other layer may use it."""
