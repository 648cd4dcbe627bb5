"""newton (NVIDIA's physics engine on warp) as a cloth backend: the only package that imports
newton; warp is imported here and, for its log level, by body.anny_model."""
