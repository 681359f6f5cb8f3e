"""The ZED stereo camera: the `StereoCamera` protocol.

Without the ZED SDK the camera is a UVC device streaming left|right side by side: OpenCV captures it (a device
index, a video file or a stream URL), the factory calibration file (`SN<serial>.conf`, INI) gives both cameras'
intrinsics, distortion and the stereo extrinsics, OpenCV rectifies, and StereoSGBM gives depth (Z = f B / d).
With pyzed (the ZED SDK's own Python API, only present with the SDK and CUDA) `source = "zed-sdk"` uses its
rectified images and depth instead.
"""

from __future__ import annotations

import configparser
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from v2f.errors import InputError
from v2f.robot.camera import ZED_RESOLUTIONS, Intrinsics
from v2f.robot.faults import DeviceFault
from v2f.robot.interfaces import StereoImage

# Depth (m, NaN where unknown) of a rectified pair: (left, right, intrinsics, max_disparity) -> (h, w). The vision
# layer's StereoSGBM is passed in from above, so the driver stays below vision.
DepthFromPair = Callable[[np.ndarray, np.ndarray, Intrinsics, int], np.ndarray]


class CameraFault(DeviceFault):
    """The camera gave no frame, or a frame of the wrong size."""


@dataclass(frozen=True)
class StereoCalibration:
    size: tuple[int, int]  # (width, height) of one camera
    left_matrix: np.ndarray
    left_distortion: np.ndarray
    right_matrix: np.ndarray
    right_distortion: np.ndarray
    rotation: np.ndarray  # right camera in the left camera's frame
    translation_m: np.ndarray

    @classmethod
    def from_zed_conf(cls, path: str | Path, resolution: str = "HD") -> StereoCalibration:
        """Read a ZED factory calibration file for one resolution (2K, FHD, HD, VGA)."""
        if resolution not in ZED_RESOLUTIONS:
            raise InputError(f"camera resolution: {resolution!r} is not one of {', '.join(ZED_RESOLUTIONS)}")
        parser = configparser.ConfigParser()
        try:
            if not parser.read(path):
                raise InputError(f"{path}: calibration file not found")
            lens = {}
            for side in ("LEFT", "RIGHT"):
                section = parser[f"{side}_CAM_{resolution}"]
                matrix = np.array(
                    [
                        [float(section["fx"]), 0.0, float(section["cx"])],
                        [0.0, float(section["fy"]), float(section["cy"])],
                        [0.0, 0.0, 1.0],
                    ]
                )
                distortion = np.array([float(section.get(k, "0")) for k in ("k1", "k2", "p1", "p2", "k3")])
                lens[side] = (matrix, distortion)
            stereo = parser["STEREO"]
            # The ZED file gives the baseline and offsets in millimetres, rotations (rad) per resolution.
            translation = (
                np.array([-float(stereo["Baseline"]), float(stereo.get("TY", "0")), float(stereo.get("TZ", "0"))])
                / 1000.0
            )
            rotation_vector = np.array([float(stereo.get(f"{k}_{resolution}", "0")) for k in ("RX", "CV", "RZ")])
        except (KeyError, ValueError, configparser.Error) as exc:
            raise InputError(f"{path}: not a ZED calibration file for {resolution} ({exc})") from None
        rotation, _ = cv2.Rodrigues(rotation_vector)
        return cls(ZED_RESOLUTIONS[resolution], *lens["LEFT"], *lens["RIGHT"], rotation, translation)

    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.translation_m))


def write_zed_conf(path: Path, intrinsics: Intrinsics, resolution: str = "VGA") -> None:
    """A ZED-format calibration file for an ideal pinhole pair (the twin's virtual ZED)."""
    lines = []
    for side in ("LEFT", "RIGHT"):
        lines += [
            f"[{side}_CAM_{resolution}]",
            f"fx={intrinsics.fx}",
            f"fy={intrinsics.fy}",
            f"cx={intrinsics.cx}",
            f"cy={intrinsics.cy}",
            "k1=0",
            "k2=0",
            "p1=0",
            "p2=0",
            "k3=0",
            "",
        ]
    lines += [
        "[STEREO]",
        f"Baseline={intrinsics.baseline_m * 1000.0}",
        "TY=0",
        "TZ=0",
        f"CV_{resolution}=0",
        f"RX_{resolution}=0",
        f"RZ_{resolution}=0",
        "",
    ]
    path.write_text("\n".join(lines))


class ZedCamera:
    def __init__(
        self,
        source: int | str,
        calibration_file: str | Path,
        depth_from_pair: DepthFromPair,
        resolution: str = "HD",
        camera_to_base: np.ndarray | None = None,
        flush_frames: int = 2,
        max_disparity: int = 256,
        timeout_s: float = 3.0,
    ) -> None:
        self.source, self.calibration_file, self.resolution = source, calibration_file, resolution
        self.depth_from_pair = depth_from_pair
        self.timeout_s = timeout_s  # a stream's open and each read; OpenCV's own default is 30 s
        self.camera_to_base = None if camera_to_base is None else np.asarray(camera_to_base, float)
        self.flush_frames, self.max_disparity = flush_frames, max_disparity
        self.capture = None
        self.sdk = None
        # A stream URL is opened for each frame: its first frame is current, and the source renders only then.
        self.per_frame = isinstance(source, str) and "://" in source

    def connect(self) -> None:
        if self.capture is not None or self.sdk is not None:
            return
        if self.source == "zed-sdk":
            self._connect_sdk()
            return
        self.calibration = StereoCalibration.from_zed_conf(self.calibration_file, self.resolution)
        width, height = self.calibration.size
        size = (width, height)
        c = self.calibration
        r1, r2, p1, p2, _, _, _ = cv2.stereoRectify(
            c.left_matrix,
            c.left_distortion.reshape(1, 5),
            c.right_matrix,
            c.right_distortion.reshape(1, 5),
            size,
            c.rotation,
            c.translation_m.reshape(3, 1),
            flags=cv2.CALIB_ZERO_DISPARITY,
            alpha=0,
        )
        self.maps = [
            cv2.initUndistortRectifyMap(m, d, r, p, size, cv2.CV_32FC1)
            for m, d, r, p in (
                (self.calibration.left_matrix, self.calibration.left_distortion, r1, p1),
                (self.calibration.right_matrix, self.calibration.right_distortion, r2, p2),
            )
        ]
        # Rectified left camera: its axes turned by R1 from the raw left camera's.
        pose = np.eye(4) if self.camera_to_base is None else self.camera_to_base.copy()
        pose[:3, :3] = pose[:3, :3] @ r1.T
        self.intrinsics = Intrinsics(
            float(p1[0, 0]),
            float(p1[1, 1]),
            float(p1[0, 2]),
            float(p1[1, 2]),
            width,
            height,
            self.calibration.baseline_m(),
            None if self.camera_to_base is None else pose,
        )
        self._open()
        if self.per_frame:
            self.capture.release()
        elif isinstance(self.source, int):
            self.capture.set(cv2.CAP_PROP_FRAME_WIDTH, 2 * width)
            self.capture.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
            self.capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)

    def _open(self) -> None:
        if self.per_frame:
            milliseconds = int(self.timeout_s * 1000)
            self.capture = cv2.VideoCapture(
                self.source,
                cv2.CAP_FFMPEG,
                [cv2.CAP_PROP_OPEN_TIMEOUT_MSEC, milliseconds, cv2.CAP_PROP_READ_TIMEOUT_MSEC, milliseconds],
            )
        else:
            self.capture = cv2.VideoCapture(self.source)
        if not self.capture.isOpened():
            self.capture = None
            raise CameraFault(f"camera {self.source!r}: cannot open")

    def _connect_sdk(self) -> None:
        try:
            import pyzed.sl as sl
        except ImportError:
            raise CameraFault("camera: source 'zed-sdk' needs the ZED SDK's pyzed") from None
        camera = sl.Camera()
        params = sl.InitParameters(
            camera_resolution=getattr(sl.RESOLUTION, self.resolution),
            depth_mode=sl.DEPTH_MODE.NEURAL,
            coordinate_units=sl.UNIT.METER,
        )
        if camera.open(params) != sl.ERROR_CODE.SUCCESS:
            raise CameraFault("camera: the ZED SDK could not open the camera")
        info = camera.get_camera_information().camera_configuration
        left = info.calibration_parameters.left_cam
        self.intrinsics = Intrinsics(
            left.fx,
            left.fy,
            left.cx,
            left.cy,
            info.resolution.width,
            info.resolution.height,
            info.calibration_parameters.get_camera_baseline(),
            self.camera_to_base,
        )
        self.sdk = (sl, camera)

    def disconnect(self) -> None:
        if self.capture is not None:
            self.capture.release()
            self.capture = None
        if self.sdk is not None:
            self.sdk[1].close()
            self.sdk = None

    def observe(self, left_only: bool = False) -> StereoImage:
        if self.sdk is not None:
            return self._observe_sdk(left_only)
        if self.capture is None:
            raise CameraFault(f"camera {self.source!r}: not connected")
        if self.per_frame:
            self._open()
        for _ in range(self.flush_frames):  # drop what the capture buffered: the frame must be current
            self.capture.grab()
        ok, frame = self.capture.read()
        if self.per_frame:
            self.capture.release()
        if not ok or frame is None:
            raise CameraFault(f"camera {self.source!r}: no frame")
        width, height = self.calibration.size
        if frame.shape[:2] != (height, 2 * width):
            raise CameraFault(
                f"camera {self.source!r}: frame {frame.shape[1]}x{frame.shape[0]}, expected a "
                f"side-by-side {2 * width}x{height}"
            )
        left, right = (
            cv2.cvtColor(cv2.remap(half, mx, my, cv2.INTER_LINEAR), cv2.COLOR_BGR2RGB)
            for half, (mx, my) in zip((frame[:, :width], frame[:, width:]), self.maps, strict=True)
        )
        if left_only:
            return StereoImage(left, None, None, self.intrinsics, time.monotonic())
        depth = self.depth_from_pair(left, right, self.intrinsics, self.max_disparity)
        return StereoImage(left, right, depth, self.intrinsics, time.monotonic())

    def _observe_sdk(self, left_only: bool) -> StereoImage:
        sl, camera = self.sdk
        if camera.grab() != sl.ERROR_CODE.SUCCESS:
            raise CameraFault("camera: ZED SDK grab failed")
        images = []
        for view in (sl.VIEW.LEFT, sl.VIEW.RIGHT):
            mat = sl.Mat()
            camera.retrieve_image(mat, view)
            images.append(np.ascontiguousarray(mat.get_data()[:, :, 2::-1]))  # BGRA -> RGB
        if left_only:
            return StereoImage(images[0], None, None, self.intrinsics, time.monotonic())
        depth = sl.Mat()
        camera.retrieve_measure(depth, sl.MEASURE.DEPTH)
        return StereoImage(images[0], images[1], depth.get_data().astype(np.float32), self.intrinsics, time.monotonic())
