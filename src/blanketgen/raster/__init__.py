"""The rasterised renderer (``render.backend: raster``): the only package importing moderngl."""
