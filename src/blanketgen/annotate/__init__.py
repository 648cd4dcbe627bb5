"""Ground truth writers (HybrIK 3DPW json, COCO keypoints) and the labels they carry: keypoint visibility, masks, blanket coverage."""
