"""Labels (keypoint visibility, masks, coverage) and every output format with its writer and
reader (HybrIK json, COCO keypoints, segments, report, render-task chunks), registered in
``formats``; HybrIK's own annotations as a reference (``reference``)."""
