"""Placement math: where the bed, the blanket and the camera go (dissertation 4.3). Plain numpy."""
