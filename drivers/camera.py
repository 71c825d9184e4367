"""The depth-camera driver: frames from OpenCV (`cv2.VideoCapture`: the OpenNI2 backend for
Kinect/Xtion/Astra-class depth cameras, or a V4L2 device streaming 16-bit depth), or a
recording replayed (a folder of 16-bit PNGs, or a video file), published as `depth_image_lcmt`
on `depth_image` exactly like the sim's frames: 16-bit PNG, intrinsics from the calibration
file, the mount, and the gimbal's angles at capture (the newest `gimbal_state`).

A frame whose gimbal angles are unknown or stale is published with `valid` false (perception
must not place people with a guessed camera direction). A camera that stops delivering is
reopened after `retry_s`, with the reason in the heartbeat.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from drivers import DeviceError
from drivers.calibration import Intrinsics, load_intrinsics
from drivers.config import CameraConfig
from lcmtypes.depth_image_lcmt import depth_image_lcmt
from lcmtypes.gimbal_state_lcmt import gimbal_state_lcmt
from runtime.node import Node, NodeState
from sim.camera import DepthCamera

RETRY_S = 1.0  # wait before reopening a camera that stopped delivering [s]
DEFAULT_DEPTH_SCALE = 0.001  # millimetres, what OpenNI and most depth PNGs hold [m per unit]


def is_depth(frame: np.ndarray | None) -> bool:
    return frame is not None and frame.dtype == np.uint16 and frame.ndim == 2


class FolderSource:
    """The 16-bit single-channel PNGs of a folder in name order (other images are skipped)."""

    def __init__(self, folder: Path, loop: bool) -> None:
        self.files = []
        self.skipped = []
        for path in sorted(folder.glob("*.png")):
            (self.files if is_depth(_read_png(path)) else self.skipped).append(path)
        if not self.files:
            raise DeviceError(f"camera {folder}: no 16-bit depth PNG in the folder")
        self.loop = loop
        self.index = 0
        self.name = str(folder)

    def read(self) -> np.ndarray | None:
        if self.index >= len(self.files):
            if not self.loop:
                return None
            self.index = 0
        frame = _read_png(self.files[self.index])
        self.index += 1
        return frame

    def close(self) -> None:
        pass


def _read_png(path: Path) -> np.ndarray | None:
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)


class CaptureSource:
    """`cv2.VideoCapture` on an OpenNI2 device, a V4L2 device or a video file."""

    def __init__(self, source: str, cfg: CameraConfig) -> None:
        self.name = source
        self.openni = source.startswith("openni2")
        if self.openni:
            if not cv2.videoio_registry.hasBackend(cv2.CAP_OPENNI2):
                raise DeviceError(
                    f"camera {source}: this OpenCV build has no OpenNI2 backend "
                    "(build OpenCV with WITH_OPENNI2, or stream depth over V4L2)"
                )
            index = int(source.partition(":")[2] or 0)
            self.cap = cv2.VideoCapture(cv2.CAP_OPENNI2 + index)
        elif source.startswith("/dev/video"):
            self.cap = cv2.VideoCapture(source, cv2.CAP_V4L2)
            self.cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"Z16 "))
            self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, cfg.width)
            self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cfg.height)
        else:  # a recording: 16-bit depth survives in lossless FFV1 (e.g. .mkv), read as it is
            self.cap = cv2.VideoCapture(source, cv2.CAP_FFMPEG, [cv2.CAP_PROP_CONVERT_RGB, 0])
        self.cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)  # keep depth as it is, no colour conversion
        self.loop = cfg.loop and not self.openni and not source.startswith("/dev/")
        self.size = (cfg.height, cfg.width)
        if not self.cap.isOpened():
            raise DeviceError(f"camera {source}: cannot open with OpenCV")

    def read(self) -> np.ndarray | None:
        if self.openni:
            if not self.cap.grab():
                return None
            ok, frame = self.cap.retrieve(None, cv2.CAP_OPENNI_DEPTH_MAP)
            return frame if ok else None
        ok, frame = self.cap.read()
        if not ok and self.loop:
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, frame = self.cap.read()
        if not ok:
            return None
        if frame.dtype == np.uint8 and frame.size == 2 * self.size[0] * self.size[1]:
            frame = frame.reshape(-1).view(np.uint16).reshape(self.size)  # raw Z16 bytes
        return frame

    def close(self) -> None:
        self.cap.release()


def open_source(cfg: CameraConfig) -> FolderSource | CaptureSource:
    path = Path(cfg.source)
    if path.is_dir():
        return FolderSource(path, cfg.loop)
    if not cfg.source.startswith("openni2") and not path.exists():
        raise DeviceError(f"camera {cfg.source}: no such device or file")
    return CaptureSource(cfg.source, cfg)


class CameraNode(Node):
    main_task = "capture"

    def __init__(self, cfg: CameraConfig, intrinsics: Intrinsics) -> None:
        super().__init__("camera")
        self.cfg = cfg
        self.k = intrinsics
        self.depth_scale = cfg.depth_scale or intrinsics.depth_scale or DEFAULT_DEPTH_SCALE
        self.source: FolderSource | CaptureSource | None = None
        self.problem = ""
        self.finished = False  # a replay without loop has shown its last frame
        self._gimbal: gimbal_state_lcmt | None = None
        self._gimbal_utime = 0
        self._retry_at = 0
        self.counts = {"frames": 0, "invalid_frames": 0, "read_failures": 0, "reopens": 0}
        self.every(cfg.rate_hz, self.capture, name="capture")
        if cfg.use_gimbal:
            self.subscribe("gimbal_state", self.on_gimbal_state)

    @classmethod
    def from_config(cls, cfg: CameraConfig) -> CameraNode:
        try:
            k = load_intrinsics(cfg.intrinsics)
        except ValueError as exc:
            raise DeviceError(f"camera: {exc}") from None
        node = cls(cfg, k)
        node.source = open_source(cfg)  # a missing camera at start-up: one line, exit 2
        return node

    def label(self) -> str:
        return f"{self.name} {self.cfg.source}"

    def on_gimbal_state(self, msg: gimbal_state_lcmt) -> None:
        if msg.valid:
            self._gimbal = msg
            self._gimbal_utime = self.now_utime()

    def on_stop(self) -> None:
        if self.source is not None:
            self.source.close()

    def capture(self) -> None:
        now = self.now_utime()
        if self.finished:
            return
        if self.source is None:
            if now < self._retry_at:
                return
            try:
                self.source = open_source(self.cfg)
                self.counts["reopens"] += 1
            except DeviceError as exc:
                self._trouble(str(exc), now)
                return
        frame = self.source.read()
        if frame is None:
            if isinstance(self.source, FolderSource):
                self.finished = True
                return
            self.counts["read_failures"] += 1
            self.source.close()
            self.source = None
            self._trouble(f"camera {self.cfg.source}: no frame; reopening", now)
            return
        self.problem = ""
        self.publish("depth_image", self.frame_message(frame, now))

    def _trouble(self, why: str, now: int) -> None:
        self.problem = self.last_error = why
        self._retry_at = now + round(RETRY_S * 1e6)

    def frame_message(self, frame: np.ndarray, now: int) -> depth_image_lcmt:
        c, k = self.cfg, self.k
        msg = depth_image_lcmt()
        msg.utime = now
        msg.height, msg.width = frame.shape[:2]
        msg.fx, msg.fy, msg.cx, msg.cy = k.fx, k.fy, k.cx, k.cy
        msg.depth_scale = self.depth_scale
        msg.mount_x, msg.mount_y, msg.mount_z = c.mount_x, c.mount_y, c.mount_z
        problem = ""
        if not is_depth(frame):
            problem = f"not a 16-bit depth frame ({frame.dtype}, shape {frame.shape})"
            frame = np.zeros(frame.shape[:2], np.uint16)
        elif (k.width, k.height) != (None, None) and (k.width, k.height) != (msg.width, msg.height):
            problem = f"frame {msg.width}x{msg.height}, calibrated for {k.width}x{k.height}"
        msg.pan, msg.tilt = c.pan, c.tilt
        if c.use_gimbal:
            g = self._gimbal
            if g is None or now - self._gimbal_utime > c.gimbal_max_age_s * 1e6:
                problem = problem or "no recent gimbal_state: camera direction unknown"
            else:
                msg.pan, msg.tilt = g.pan, g.tilt
        msg.png = DepthCamera.encode_png(frame)
        msg.num_bytes = len(msg.png)
        msg.valid = not problem
        self.counts["frames"] += 1
        if problem:
            self.counts["invalid_frames"] += 1
            self.last_error = f"camera {c.source}: {problem}"
        return msg

    def state(self) -> int:
        if self.problem:
            return NodeState.ERROR
        return NodeState.RUNNING if self.counts["frames"] else NodeState.STARTING

    def status_detail(self) -> dict:
        src = self.source
        return {
            "source": self.cfg.source,
            "problem": self.problem,
            "finished": self.finished,
            "skipped_files": [p.name for p in src.skipped] if isinstance(src, FolderSource) else [],
            "intrinsics": [self.k.fx, self.k.fy, self.k.cx, self.k.cy],
            "depth_scale": self.depth_scale,
            **self.counts,
        }
