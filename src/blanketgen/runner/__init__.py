"""Jobs: augmentation of a 3DPW root, and the embedded demo."""
