%YAML 1.2
---
# Depth intrinsics of a Kinect v1-class camera at 640x480 (the OpenNI defaults): replace with
# your camera's calibration (e.g. saved by cv2.calibrateCamera users with cv2.FileStorage).
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 525., 0., 319.5, 0., 525., 239.5, 0., 0., 1. ]
depth_scale: 0.001
