"""Episodes recorded at the protocol boundary, the same way on the twin, the emulated cell and the real cell.

An `EpisodeRecorder` listens to `Robot.send_action`. At a fixed rate it reads what the devices report (joints,
TCP, gripper, load cell) through their protocols, beside the command actually sent in that tick; the camera's left
image at its own, lower rate (each frame refers to the latest image). Reading the devices changes nothing the
controller sees: the twin's load cell noise is a function of the sample, not of how often it is read.

Each frame also carries what the controller perceived before it moved (`GOAL_NAMES`: the fruit's centre, yaw and
width from the camera, and the set-point from the model): the episode's task, without which a policy learned from the
recordings could not tell one fruit from the next (lerobot's `observation.environment_state`).

`recording.npz` holds the arrays and `recording.json` what they mean: rates, names, the episode's outcome and checks.
`v2f export lerobot` turns run directories of recordings into a LeRobot dataset (`v2f.control.lerobot_export`).
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from v2f.config import MAX_SEED
from v2f.control.checks import CHECKS_SCHEMA
from v2f.control.controller import EpisodeLog
from v2f.errors import InputError
from v2f.io import atomic_write
from v2f.lab.priors import CULTIVARS, HYDRATION_STATES
from v2f.model.setpoint import SetPoint
from v2f.robot.command import SentCommand
from v2f.robot.interfaces import Robot
from v2f.robot.so3 import so3_log
from v2f.robot.ur10e import JOINT_NAMES
from v2f.schema import Format, exactly, integer, of_dataclass, one_of, text
from v2f.vision.measure import Measurement

STATE_NAMES: tuple[str, ...] = (
    *(f"{joint}_rad" for joint in JOINT_NAMES),
    *(f"tcp_{axis}_m" for axis in "xyz"),
    *(f"tcp_r{axis}_rad" for axis in "xyz"),  # the TCP orientation as a rotation vector, base frame
    "gripper_pos",  # the POS register reported, 0 open .. 255 closed
    "gripper_width_m",
    "load_cell_n",
)
ACTION_NAMES: tuple[str, ...] = (*(f"{joint}_target_rad" for joint in JOINT_NAMES), "gripper_request_pos")
GOAL_NAMES: tuple[str, ...] = (
    *(f"fruit_{axis}_m" for axis in "xyz"),  # the measured centre, workcell frame
    "fruit_yaw_rad",  # of its length axis
    "fruit_width_m",  # Y0
    "f_set_n",  # the set-point the policy grips at
)
IMAGE_SIZE = (94, 168)  # (height, width): the ZED's 376x672 left image at a quarter, the learning env's pixels


@dataclass(frozen=True)
class RecorderConfig:
    rate_hz: float = 25.0
    camera_hz: float = 2.0  # a twin's render costs ~0.1 s of CPU: 24 per 12 s episode; 0: no images

    def __post_init__(self) -> None:
        if not (0 <= self.camera_hz <= self.rate_hz <= 500 and self.rate_hz > 0):
            raise InputError("recorder: rates must satisfy 0 <= camera_hz <= rate_hz <= 500 Hz, rate_hz > 0")


RECORDING_FORMAT = Format(
    "recording.json",
    "v2f-recording/3",
    {
        "config": of_dataclass(RecorderConfig),  # its ranges: RecorderConfig's own validation
        "frames": integer(1, 10**9),
        "images": integer(0, 10**9),
        "state_names": exactly(list(STATE_NAMES)),
        "goal_names": exactly(list(GOAL_NAMES)),
        "action_names": exactly(list(ACTION_NAMES)),
        "image_size": exactly(list(IMAGE_SIZE)),
        "episode": {
            "backend": one_of("sim", "hw"),
            "policy": text,
            "cultivar": one_of(*CULTIVARS),
            "hydration": one_of(*HYDRATION_STATES),
            "seed": integer(0, MAX_SEED),
            "outcome": text,
            "checks": CHECKS_SCHEMA,
        },
    },
    "recording",
)


def fruit_goal(measurement: Measurement | None, setpoint: SetPoint | None) -> np.ndarray:
    """The `GOAL_NAMES` vector of a perceived fruit and its set-point (NaN before both are known)."""
    if measurement is None or setpoint is None:
        return np.full(len(GOAL_NAMES), np.nan)
    return np.array(
        [*measurement.centre_m, np.radians(measurement.orientation_deg), measurement.Y0_cm / 100, setpoint.F_set_N]
    )


def goal_of(log: EpisodeLog) -> Callable[[], np.ndarray]:
    """The goal of a controller's episode as its log knows it, read at each frame."""
    return lambda: fruit_goal(log.measurement, log.setpoint)


class EpisodeRecorder:
    def __init__(
        self, robot: Robot, config: RecorderConfig | None = None, goal: Callable[[], np.ndarray] | None = None
    ) -> None:
        """`goal`: each frame's `GOAL_NAMES` vector (`goal_of` a controller's log); without it, none is known."""
        self.robot, self.config = robot, config or RecorderConfig()
        self.goal = goal or (lambda: fruit_goal(None, None))
        self.time_s: list[float] = []
        self.state: list[np.ndarray] = []
        self.goals: list[np.ndarray] = []
        self.action: list[np.ndarray] = []
        self.clamped: list[bool] = []
        self.image_index: list[int] = []
        self.images: list[np.ndarray] = []
        self._next_s = self._next_image_s = -np.inf
        robot.listeners.append(self.on_sent)

    def on_sent(self, sent: SentCommand) -> None:
        now = self.robot.clock.now()
        if now < self._next_s - 1e-9:
            return
        self._next_s = _next(self._next_s, now, self.config.rate_hz)
        robot = self.robot
        arm, gripper, force = robot.arm.observe(), robot.gripper.observe(), robot.load_cell.observe()
        tcp = arm.tcp_pose
        self.time_s.append(now)
        self.state.append(
            np.concatenate(
                [arm.q, tcp[:3, 3], so3_log(tcp[:3, :3]), [gripper.position, gripper.width_m, force.force_n]]
            )
        )
        self.goals.append(self.goal())
        request = robot.last_request.position if robot.last_request is not None else gripper.position
        self.action.append(np.append(sent.q_target_rad, request))
        self.clamped.append(bool(sent.clamps))
        if self.config.camera_hz > 0 and now >= self._next_image_s - 1e-9:
            self._next_image_s = _next(self._next_image_s, now, self.config.camera_hz)
            self.images.append(_small(robot.camera.observe(left_only=True).left))
        self.image_index.append(len(self.images) - 1)  # -1: no image (yet)

    def __len__(self) -> int:
        return len(self.time_s)

    def save(self, directory: Path, episode: dict) -> None:
        """Write `recording.npz` and `recording.json` (with `episode`: what the run was and how it ended)."""
        if not self.time_s or not np.all(np.isfinite(self.goals)):
            return  # nothing moved (a refused fruit), or nothing was perceived: no task to learn from
        arrays = {
            "time_s": np.asarray(self.time_s),
            "state": np.asarray(self.state, np.float32),
            "goal": np.asarray(self.goals, np.float32),
            "action": np.asarray(self.action, np.float32),
            "clamped": np.asarray(self.clamped),
            "image_index": np.asarray(self.image_index, np.int64),
            "images": np.asarray(self.images, np.uint8).reshape(-1, *IMAGE_SIZE, 3),
        }
        atomic_write(directory / "recording.npz", lambda tmp: np.savez_compressed(tmp.open("wb"), **arrays))
        meta = {
            "config": asdict(self.config),
            "frames": len(self.time_s),
            "images": len(self.images),
            "state_names": list(STATE_NAMES),
            "goal_names": list(GOAL_NAMES),
            "action_names": list(ACTION_NAMES),
            "image_size": list(IMAGE_SIZE),
            "episode": episode,
        }
        RECORDING_FORMAT.write(directory / RECORDING_FORMAT.file, meta)


def _next(scheduled_s: float, now_s: float, rate_hz: float) -> float:
    """The next sampling instant after one taken at `now_s`: on the fixed grid, or (after a stall) from now."""
    following = scheduled_s + 1.0 / rate_hz
    return following if following > now_s else now_s + 1.0 / rate_hz


def _small(rgb: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.resize(rgb, IMAGE_SIZE[::-1], interpolation=cv2.INTER_AREA)


@dataclass
class Recording:
    """A recording read back from a run directory, validated."""

    directory: Path
    meta: dict
    time_s: np.ndarray
    state: np.ndarray
    goal: np.ndarray
    action: np.ndarray
    image_index: np.ndarray
    images: np.ndarray

    @property
    def fps(self) -> float:
        return float(self.meta["config"]["rate_hz"])


def load_recording(directory: Path) -> Recording:
    """The recording of a run directory; InputError naming the file and the fault when it is missing or malformed."""
    meta_path, data_path = directory / "recording.json", directory / "recording.npz"
    if not meta_path.is_file() or not data_path.is_file():
        raise InputError(f"{directory}: no recording (recording.json and recording.npz); run v2f run with recording on")
    meta = RECORDING_FORMAT.read(meta_path)
    try:
        with np.load(data_path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in ("time_s", "state", "goal", "action", "image_index", "images")}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{directory}: unreadable recording ({exc})") from None
    kinds = {"time_s": "f", "state": "f", "goal": "f", "action": "f", "image_index": "iu", "images": "u"}
    wrong = [k for k, kind in kinds.items() if arrays[k].dtype.kind not in kind]
    if wrong or arrays["images"].dtype.itemsize != 1 or arrays["time_s"].ndim != 1:
        detail = ", ".join(f"{k} is {arrays[k].dtype}" for k in wrong) or "images must be uint8, time_s 1-D"
        raise InputError(f"{directory}: recording.npz holds the wrong types ({detail})")
    n = len(arrays["time_s"])
    expected = {
        "state": (n, len(STATE_NAMES)),
        "goal": (n, len(GOAL_NAMES)),
        "action": (n, len(ACTION_NAMES)),
        "image_index": (n,),
        "images": (len(arrays["images"]), *IMAGE_SIZE, 3),
    }
    shapes_ok = all(arrays[k].shape == shape for k, shape in expected.items())
    if not shapes_ok or n == 0 or n != meta["frames"] or len(arrays["images"]) != meta["images"]:
        raise InputError(f"{directory}: recording.npz does not match recording.json's layout (frames, shapes)")
    try:
        RecorderConfig(**meta["config"])
    except (TypeError, KeyError, InputError) as exc:
        raise InputError(f"{directory}: recording.json's config is not a recorder's ({exc})") from None
    finite = all(np.all(np.isfinite(arrays[k])) for k in ("time_s", "state", "goal", "action"))
    index, images = arrays["image_index"], len(arrays["images"])
    # Recorded without a camera, every frame refers to no image (-1).
    indices_ok = np.all((index >= 0) & (index < images)) if images else np.all(index == -1)
    if not finite or not indices_ok or np.any(np.diff(arrays["time_s"]) <= 0):
        raise InputError(f"{directory}: recording.npz holds non-finite values, unordered times or bad image indices")
    return Recording(directory, meta, **arrays)
