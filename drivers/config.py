"""The hardware file: which drivers run on the real robot, their devices, baud rates and
calibration (`config/hardware.yaml` is the documented example). Validated like a scenario
(`domain.config`): a typo or a wrong type stops with one line naming the file and the key.

    rplidar: {port: /dev/ttyUSB0, baud: 115200}
    camera: {source: openni2, intrinsics: kinect.xml}
    gimbal_leash:
      port: /dev/ttyACM0
      tension: {offset_counts: 8388.0, newtons_per_count: 0.0021}   # from --calibrate

A driver whose section is absent is not started. Relative paths are relative to the file.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from domain.config import ConfigError, from_dict, load_yaml, require_positive

DRIVER_NAMES = ("rplidar", "camera", "gimbal_leash")


@dataclass(frozen=True)
class RplidarConfig:
    """RPLIDAR A1/A2 on a USB serial adapter; the scan grid is the sim's."""

    port: str  # serial device, e.g. /dev/ttyUSB0 or a /dev/serial/by-id/... link
    baud: int = 115200  # A1/A2: 115200; A2M8 with newer firmware, A3: 256000 [bit/s]
    num_beams: int = 360  # beams of the published grid [-]
    range_min: float = 0.15  # closer returns are dropped [m]
    range_max: float = 12.0  # farther returns are dropped [m]
    poll_hz: float = 200.0  # serial reads per second [Hz]
    response_timeout_s: float = 1.0  # a request unanswered this long: wrong device [s]
    silent_timeout_s: float = 1.0  # no bytes this long while scanning: reconnect [s]
    retry_s: float = 1.0  # wait before reopening a failed port [s]
    reset_wait_s: float = 1.0  # after RESET the device reboots (it prints a banner) [s]
    motor_dtr: bool = True  # drive the A1's motor through the adapter's DTR line

    def __post_init__(self) -> None:
        require_positive(self, "baud", "num_beams", "range_max", "poll_hz", "response_timeout_s")
        require_positive(self, "silent_timeout_s", "retry_s", "reset_wait_s")


@dataclass(frozen=True)
class TensionCalibration:
    """Load cell: tension = (counts - offset_counts) * newtons_per_count (`--calibrate`)."""

    offset_counts: float = 0.0  # raw reading with the leash unloaded [counts]
    newtons_per_count: float = 1.0  # [N/count]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.newtons_per_count) and self.newtons_per_count != 0):
            raise ValueError(f"newtons_per_count must be non-zero, got {self.newtons_per_count}")

    def newtons(self, counts: float) -> float:
        return (counts - self.offset_counts) * self.newtons_per_count


@dataclass(frozen=True)
class GimbalLeashConfig:
    """The microcontroller carrying the pan/tilt gimbal and the leash load cell."""

    port: str  # serial device, e.g. /dev/ttyACM0
    baud: int = 115200  # [bit/s]
    tension: TensionCalibration = field(default_factory=TensionCalibration)
    pan_min: float = -3.6  # command limits, as the sim's gimbal [rad]
    pan_max: float = 3.6  # [rad]
    tilt_min: float = -0.5  # [rad]
    tilt_max: float = 1.0  # [rad]
    poll_hz: float = 200.0  # serial reads per second [Hz]
    hello_timeout_s: float = 3.0  # an Arduino reboots when the port opens: wait this long [s]
    silent_timeout_s: float = 0.5  # no reading this long: reconnect [s]
    retry_s: float = 1.0  # [s]

    def __post_init__(self) -> None:
        require_positive(self, "baud", "poll_hz", "hello_timeout_s", "silent_timeout_s", "retry_s")


@dataclass(frozen=True)
class CameraConfig:
    """Depth camera read with OpenCV, or a recording replayed."""

    # "openni2" (or "openni2:N"), a V4L2 device "/dev/videoN", a folder of 16-bit PNGs or a
    # video file.
    source: str
    intrinsics: str  # OpenCV YAML/XML (or OpenNI XML) calibration file
    rate_hz: float = 15.0  # frames published per second [Hz]
    depth_scale: float | None = None  # [m per unit]; default the calibration's, else 0.001
    mount_x: float = -0.1  # optical centre in the body frame (as the sim's camera) [m]
    mount_y: float = 0.0  # [m]
    mount_z: float = 0.45  # [m]
    # Without a gimbal (or before its first `gimbal_state`), frames carry these angles.
    pan: float = math.pi  # [rad]
    tilt: float = 0.15  # [rad], positive looks down
    gimbal_max_age_s: float = 0.2  # an older gimbal_state is not trusted: frame invalid [s]
    use_gimbal: bool = True  # false: a fixed camera at (pan, tilt)
    loop: bool = True  # replay: start again after the last frame
    width: int = 640  # V4L2 capture size [px]
    height: int = 480  # [px]

    def __post_init__(self) -> None:
        require_positive(self, "rate_hz", "gimbal_max_age_s", "width", "height")
        if self.depth_scale is not None:
            require_positive(self, "depth_scale")


@dataclass(frozen=True)
class HardwareFile:
    rplidar: RplidarConfig | None = None
    camera: CameraConfig | None = None
    gimbal_leash: GimbalLeashConfig | None = None


@dataclass(frozen=True)
class Hardware:
    path: Path
    rplidar: RplidarConfig | None
    camera: CameraConfig | None
    gimbal_leash: GimbalLeashConfig | None

    @classmethod
    def load(cls, path: str | Path) -> Hardware:
        path = Path(path)
        raw = from_dict(HardwareFile, load_yaml(path), str(path))
        camera = raw.camera
        if camera is not None:
            camera = dataclasses.replace(
                camera,
                source=_relative(path, camera.source),
                intrinsics=_relative(path, camera.intrinsics),
            )
        return cls(path, raw.rplidar, camera, raw.gimbal_leash)

    def drivers(self) -> tuple[str, ...]:
        """The drivers this file configures, in start order."""
        return tuple(name for name in DRIVER_NAMES if getattr(self, name) is not None)

    def section(self, name: str):
        cfg = getattr(self, name)
        if cfg is None:
            raise ConfigError(f"{self.path}: no '{name}' section")
        return cfg

    def missing_devices(self) -> list[str]:
        """One line per configured device or recording that does not exist."""
        out = []
        for name in self.drivers():
            cfg = getattr(self, name)
            dev = cfg.source if name == "camera" else cfg.port
            if not dev.startswith("openni2") and not Path(dev).exists():
                out.append(f"{name}: {dev}: no such device or file")
        return out


def _relative(base_file: Path, value: str) -> str:
    """`value` as a path relative to the hardware file, unless it names a device or backend."""
    if value.startswith(("/", "openni2")):
        return value
    return str((base_file.parent / value).resolve())
