"""Depth-camera intrinsics from a calibration file, in either of the two layouts found in the
wild:

- OpenCV `FileStorage` YAML/XML (what `cv2.calibrateCamera` users save): a 3x3 `camera_matrix`
  (or `K`), optional `image_width`, `image_height` and `depth_scale` [m per unit];
- the OpenNI/PCL grabber XML (`<depth><focal_length_x>...<z_multiplication_factor>` beside an
  `<rgb>` block, as in the Kinect frames' `no_person_intrinsics.xml`), which is not a single-root
  XML document, so it is read with ElementTree inside a wrapper element.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np


class CalibrationError(ValueError):
    """A calibration file that cannot be read or lacks the intrinsics."""


@dataclass(frozen=True)
class Intrinsics:
    fx: float  # [px]
    fy: float  # [px]
    cx: float  # [px]
    cy: float  # [px]
    depth_scale: float | None = None  # [m per unit] when the file says
    width: int | None = None  # [px] when the file says
    height: int | None = None


def load_intrinsics(path: str | Path) -> Intrinsics:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read: {exc.strerror}") from None
    if "<depth>" in text and "focal_length_x" in text:
        return _openni_xml(path, text)
    return _opencv_storage(path)


def _openni_xml(path: Path, text: str) -> Intrinsics:
    body = text.split("?>", 1)[1] if text.lstrip().startswith("<?xml") else text
    try:
        root = ET.fromstring(f"<calibration>{body}</calibration>")
    except ET.ParseError as exc:
        raise CalibrationError(f"{path}: not valid XML: {exc}") from None
    depth = root.find("depth")
    assert depth is not None  # checked by the caller's sniffing

    def number(name: str) -> float | None:
        node = depth.find(name)
        if node is None or node.text is None:
            return None
        try:
            return float(node.text)
        except ValueError:
            raise CalibrationError(f"{path}: depth/{name}: not a number: {node.text!r}") from None

    fx, fy = number("focal_length_x"), number("focal_length_y")
    cx, cy = number("principal_point_x"), number("principal_point_y")
    if fx is None or fy is None or cx is None or cy is None:
        raise CalibrationError(f"{path}: depth/ needs focal_length_x/y and principal_point_x/y")
    return Intrinsics(fx, fy, cx, cy, number("z_multiplication_factor"))


def _opencv_storage(path: Path) -> Intrinsics:
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        raise CalibrationError(f"{path}: not an OpenCV YAML/XML file: {exc}") from None
    try:
        if not fs.isOpened():
            raise CalibrationError(f"{path}: not an OpenCV YAML/XML file")
        k = None
        for name in ("camera_matrix", "K"):
            node = fs.getNode(name)
            if not node.empty():
                k = node.mat()
                break
        if k is None or np.asarray(k).shape != (3, 3):
            raise CalibrationError(f"{path}: no 3x3 camera_matrix (or K)")

        def opt(name: str) -> float | None:
            node = fs.getNode(name)
            return None if node.empty() else node.real()

        width, height = opt("image_width"), opt("image_height")
        return Intrinsics(
            float(k[0, 0]),
            float(k[1, 1]),
            float(k[0, 2]),
            float(k[1, 2]),
            opt("depth_scale"),
            None if width is None else int(width),
            None if height is None else int(height),
        )
    finally:
        fs.release()
