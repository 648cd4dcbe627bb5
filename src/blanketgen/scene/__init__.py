"""Placement math: where the bed, the blanket and the camera go (seed 4.3). Plain numpy."""
