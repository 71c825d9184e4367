# The real robot's sensor drivers (drivers/config.py has every field, its unit and default).
# `make run-robot ARGS="--real-robot --hardware config/hardware.yaml --lcm-url ..."` starts
# the drivers named here and stops them with the mission; delete a section to leave that
# driver out (e.g. when you run your own). Relative paths are relative to this file.

rplidar:                       # RPLIDAR A1/A2 on its USB serial adapter
  port: /dev/ttyUSB0           # better: the adapter's /dev/serial/by-id/... link
  baud: 115200                 # A1/A2M8: 115200; A3 and some A2 firmware: 256000
  num_beams: 360               # the published grid: 360 beams from -pi, counter-clockwise
  range_min: 0.15              # [m]
  range_max: 12.0              # [m]

camera:                        # depth camera through OpenCV
  source: openni2              # openni2[:N], /dev/videoN (Z16 depth over V4L2), a folder of
                               # 16-bit PNGs, or a video file
  intrinsics: camera_intrinsics.yaml   # OpenCV YAML/XML or OpenNI XML calibration
  rate_hz: 15.0
  mount_x: -0.1                # optical centre in the body frame, with the gimbal [m]
  mount_y: 0.0
  mount_z: 0.45

gimbal_leash:                  # the gimbal + load-cell board (firmware/gimbal_leash)
  port: /dev/ttyACM0
  baud: 115200
  tension:                     # from `python -m apps.gimbal_leash --port ... --calibrate --load 49`
    offset_counts: 0.0         # raw reading with the leash unloaded [counts]
    newtons_per_count: 0.0021  # [N/count]; an HX711 at gain 128 on a 50 kg cell is ~this
