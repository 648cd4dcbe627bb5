"""Ground truth writers: HybrIK's 3DPW json (and, later, COCO keypoints)."""
