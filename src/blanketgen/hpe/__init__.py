"""Off-the-shelf pose models scored on BlanketGen's output (``blanketgen baseline``)."""
