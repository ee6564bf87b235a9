"""3D keypoints (MediaPipe, COCO, Human3.6M, Azure Kinect, Xsens segment origins) as joints."""
