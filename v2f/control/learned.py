"""A behaviour-cloning grasp policy: trained on recorded twin episodes exported as a LeRobot dataset
(`v2f train-bc`), run on any backend through `Robot.send_action` (`v2f run --policy learned:DIR`).

It imitates the demonstrations at their keyframes (waypoint-based imitation, as in AWE): each recorded episode is
cut where its command stream changes what it does (a motion ends, the gripper starts closing or opening), and a
network learns, from where the TCP is at the start of a step (in the frame of the fruit the camera perceived) and
whether the gripper has been told to close, what the demonstration did next: a joint move or a straight line to a
TCP pose (in the same frame, so one policy serves every fruit on the stand), close, open, or done. The controller's planners and its
force-controlled closing execute each step, one `StepCommand` per tick, on whichever backend runs it.

Why keyframes, not one command per frame (measured on a held-out Ajwa, seed 1001, 23 demonstrations): eight
frame-level variants missed. In joint space the arm ended 1 to 2 cm off the fruit and hit the stand (37.6 N); with
the last frame's motion as input it ran away within 0.4 s; looking five frames ahead in the TCP's space, with
corrective augmentation, it reached the fruit 4 to 11 mm and 4 degrees off, and the first pad to touch pushed the
load cell past F_y (1.26 N against 1.24 N). A 2 mm grasp tolerance is what the frame-level field could not hold.

What stays outside the network is what must never be learned: the camera's measurement and the model's set-point
(the policy is `v2f`'s, so a learned policy grips at the set-point the envelope allows, or refuses the fruit), the
force limit (over F_y the closing aborts and opens), the joint limits of `limit_step` and the cell's safety layer.
"""

from __future__ import annotations

import itertools
import json
import math
import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import TimeoutError as FuturesTimeout
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from v2f import exact
from v2f.control.controller import GraspController
from v2f.control.lerobot_export import INFO_FORMAT
from v2f.control.motion import tool_pose
from v2f.control.recorder import ACTION_NAMES, GOAL_NAMES, STATE_NAMES, fruit_goal
from v2f.errors import InputError
from v2f.io import METADATA, atomic_write, atomic_write_json, json_text, read_sealed_dir, seal, sha256_file, staged_dir
from v2f.model.setpoint import SetPoint
from v2f.robot.faults import Abort
from v2f.robot.so3 import matvec3, rotation_product, so3_exp, so3_log
from v2f.schema import FINITE, Format, exactly, integer, mapping, number, of_dataclass, sha256_hex, sized, text

BC_FORMAT = "v2f-bc/1"
WEIGHTS = "policy.safetensors"
STEP_KINDS: tuple[str, ...] = ("joint", "linear", "close", "open", "done")
# What decides the next step, and nothing else. The fruit's width, the set-point and the load cell are the closing's
# business (the controller's); the fruit's pose enters as the frame everything is expressed in. Measured with three
# demonstrations: a set-point 0.05 N off theirs, or a fruit 1.5 mm lower, read as inputs, made a new situation of a
# held-out fruit (a straight line from home instead of the joint move; closing before the pre-grasp pose).
FEATURE_NAMES: tuple[str, ...] = (
    *(f"tcp_in_fruit_{axis}_m" for axis in "xyz"),  # where the joints put the TCP, in the fruit's frame
    "gripper_request_closed",  # the request in force is above the open one
    "gripper_has_closed",  # in this episode: the home pose before the grasp is not the one after it
)
OUTPUT_NAMES: tuple[str, ...] = (
    *(f"waypoint_{axis}_m" for axis in "xyz"),  # for "joint" and "linear", in the fruit's frame
    *(f"waypoint_r{axis}_rad" for axis in "xyz"),  # its orientation there (rotation vector)
    *(f"kind_{kind}" for kind in STEP_KINDS),  # logits
)
CLOSED_COUNTS = 5  # the request this far above the open one: the gripper has been told to close
STILL_RAD = 1e-6  # a joint target that moves less than this between frames: the motion has ended
PERTURB_POSITION_M = 0.003  # the augmentation: where a step starts varies by the planners' settle tolerance
MAX_STEPS = 24  # a demonstration takes ten
INPUT_STD_FLOOR = 0.01  # 1 cm, or 0.01 of a flag: finer spreads across the demonstrations are not a scale


@dataclass(frozen=True)
class BCConfig:
    hidden: int = 128
    layers: int = 2
    epochs: int = 2000
    augment: int = 40  # perturbed copies of each step per epoch
    learning_rate: float = 3e-3
    seed: int = 0

    def __post_init__(self) -> None:
        # A network and a batch a workstation trains in minutes: a larger one is a typo or a hostile file.
        bounds = {"hidden": 4096, "layers": 16, "epochs": 100_000, "augment": 200}
        values = {k: getattr(self, k) for k in bounds}
        if not all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= bounds[k] for k, v in values.items()):
            limits = ", ".join(f"{k} 1..{n}" for k, n in bounds.items())
            raise InputError(f"train-bc: expected whole numbers {limits}, got {values}")
        if not 0 < self.learning_rate <= 1:
            raise InputError(f"train-bc: learning_rate must be in (0, 1], got {self.learning_rate!r}")
        if not 0 <= self.seed < 2**32:
            raise InputError(f"train-bc: seed must be 0 <= seed < 2**32, got {self.seed!r}")


_NORMALISATION = {
    "input_mean": sized(FINITE, len(FEATURE_NAMES), len(FEATURE_NAMES)),
    "input_std": sized(number(0.0, math.inf, low_open=True), len(FEATURE_NAMES), len(FEATURE_NAMES)),
    "waypoint_mean": sized(FINITE, 6, 6),
    "waypoint_std": sized(number(0.0, math.inf, low_open=True), 6, 6),
}
POLICY_METADATA = Format(
    METADATA,
    BC_FORMAT,
    {
        "config": of_dataclass(BCConfig),  # its ranges: BCConfig's own validation
        "feature_names": exactly(list(FEATURE_NAMES)),
        "output_names": exactly(list(OUTPUT_NAMES)),
        "normalisation": _NORMALISATION,
        "training": {
            "episodes": integer(1, 10**7),
            "steps": integer(1, 10**9),
            "final_loss": number(0.0),
            "kinds_right": number(0.0, 1.0),
            "worst_waypoint_error_m": number(0.0),
            "datasets": [text],
        },
        "files": mapping(exactly(WEIGHTS), sha256_hex),
        "manifest_sha256": sha256_hex,
    },
    "learned policy metadata",
)


def fruit_frame(goal: np.ndarray) -> np.ndarray:
    """The perceived fruit's frame (4x4, workcell): at its centre, x along its length axis (its measured yaw)."""
    yaw = float(goal[GOAL_NAMES.index("fruit_yaw_rad")])
    c, s = math.cos(yaw), math.sin(yaw)
    frame = np.eye(4)
    frame[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    frame[:3, 3] = goal[:3]
    return frame


def features(tcp_position: np.ndarray, request_closed, has_closed, goal: np.ndarray) -> np.ndarray:
    """`FEATURE_NAMES` of steps' starts: (n, ...) arrays, or one step's scalars and vectors. The TCP is given in
    the fruit's frame, so a fruit turned on the stand needs no demonstration of its own."""
    tcp, goal = np.atleast_2d(tcp_position), np.atleast_2d(goal)
    yaw, (dx, dy, dz) = goal[:, GOAL_NAMES.index("fruit_yaw_rad")], (tcp - goal[:, :3]).T
    c, s = exact.cos(yaw), exact.sin(yaw)
    in_fruit = np.c_[c * dx + s * dy, -s * dx + c * dy, dz]  # R_z(yaw)^T
    flags = [np.broadcast_to(np.asarray(v, float), len(tcp)) for v in (request_closed, has_closed)]
    return np.column_stack([in_fruit, *flags])


def waypoint_in_fruit(pose: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A TCP pose as the network gives it: position and rotation vector in the fruit's frame."""
    frame, pose = fruit_frame(goal), np.asarray(pose, float)
    to_fruit = frame[:3, :3].T  # a rigid inverse in fixed-order sums: the same bits on every CPU
    position = matvec3(to_fruit, pose[:3, 3] - frame[:3, 3])
    return np.r_[position, so3_log(rotation_product(to_fruit, pose[:3, :3]))]


def waypoint_pose(waypoint: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """`waypoint_in_fruit`'s inverse."""
    frame, pose = fruit_frame(goal), np.eye(4)
    pose[:3, :3] = rotation_product(frame[:3, :3], so3_exp(waypoint[3:]))  # no BLAS: the same bits on every CPU
    pose[:3, 3] = matvec3(frame[:3, :3], waypoint[:3]) + frame[:3, 3]
    return pose


@dataclass(frozen=True)
class Step:
    """One keyframe of a demonstration: where it started and what it did next."""

    start: int  # the frame the step starts from
    kind: str
    waypoint: np.ndarray | None  # 4x4 TCP pose for "joint" and "linear"


def keyframes(state: np.ndarray, action: np.ndarray) -> list[Step]:
    """A recorded episode's steps: each motion of the joint targets to where it stopped, each change of the gripper
    request, and "done" at the end."""
    targets, request = action[:, :6], action[:, 6]
    moving = np.r_[False, np.abs(np.diff(targets, axis=0)).max(axis=1) > STILL_RAD]
    steps, k, n = [], 1, len(request)
    while k < n:
        if moving[k]:
            end = k
            while end + 1 < n and moving[end + 1]:
                end += 1
            path = np.array([tool_pose(q)[:3, 3] for q in targets[k - 1 : end + 1]])
            steps.append(Step(k - 1, "linear" if _straight(path) else "joint", tool_pose(targets[end])))
            k = end + 1
        elif request[k] != request[k - 1]:
            direction = np.sign(request[k] - request[k - 1])
            steps.append(Step(k - 1, "close" if direction > 0 else "open", None))
            # One step for the whole closing (single counts with waits between them) or opening.
            while k + 1 < n and not moving[k + 1] and np.sign(request[k + 1] - request[k]) in (0, direction):
                k += 1
            k += 1
        else:
            k += 1
    return [*steps, Step(n - 1, "done", None)]


def _straight(path: np.ndarray) -> bool:
    """Whether a TCP path keeps within 1 mm of its chord (a linear move; a joint move bows out)."""
    chord = path[-1] - path[0]
    length = float(np.linalg.norm(chord))
    if length < 1e-4:
        return True
    offsets = path - path[0]
    along = offsets @ (chord / length)
    return float(np.linalg.norm(offsets - np.outer(along, chord / length), axis=1).max()) < 1e-3


@dataclass(frozen=True)
class Demonstrations:
    """The keyframes of every episode: inputs and targets of the network."""

    tcp_position: np.ndarray  # (m, 3) at each step's start
    flags: np.ndarray  # (m, 2): request closed, has closed
    goal: np.ndarray  # (m, len(GOAL_NAMES))
    waypoint: np.ndarray  # (m, 6): position minus fruit, rotation vector (zeros where there is none)
    kind: np.ndarray  # (m,) index into STEP_KINDS
    episodes: int
    roots: tuple[str, ...] = ()  # the datasets they came from

    def pairs(self, rng: np.random.Generator | None, position_sd_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(inputs, waypoints) with each step's start moved by a random offset (none without `rng`): the next
        waypoint stays where the demonstration went."""
        offset = rng.normal(0.0, position_sd_m, self.tcp_position.shape) if rng is not None else 0.0
        position = self.tcp_position + offset
        return features(position, *self.flags.T, self.goal), self.waypoint


def read_demonstrations(roots: list[Path]) -> Demonstrations:
    """Every episode of the LeRobot datasets in `roots` (as `v2f export lerobot` writes them), validated and cut
    into keyframes."""
    import pyarrow.parquet as pq

    parts: dict[str, list] = {k: [] for k in ("tcp", "flags", "goal", "waypoint", "kind")}
    episodes = 0
    keys = ("observation.state", "observation.environment_state", "action")
    expected = dict(zip(keys, (STATE_NAMES, GOAL_NAMES, ACTION_NAMES), strict=True))
    for root in roots:
        info = INFO_FORMAT.read(root / "meta" / INFO_FORMAT.file)
        try:
            names = {k: tuple(info["features"][k]["names"] or ()) for k in keys}
            tables = [pq.read_table(p) for p in sorted((root / "data").rglob("*.parquet"))]
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as exc:
            raise InputError(f"{root}: not a LeRobot dataset of v2f recordings ({type(exc).__name__}: {exc})") from None
        if names != expected or not tables:
            raise InputError(f"{root}: its features are not v2f's (state, environment_state, action): export it again")
        for table in tables:
            try:
                columns = {k: np.asarray(table.column(k).to_pylist(), float) for k in (*keys, "episode_index")}
            except (KeyError, ValueError, TypeError) as exc:
                raise InputError(f"{root}: a data file lacks v2f's columns ({exc})") from None
            if not all(np.all(np.isfinite(v)) for v in columns.values()):
                raise InputError(f"{root}: a data file holds non-finite values")
            for episode in np.unique(columns["episode_index"]):
                rows = columns["episode_index"] == episode
                state, goal, action = (columns[k][rows] for k in keys)
                widths = {k: len(expected[k]) for k in keys}
                if any(columns[k].ndim != 2 or columns[k].shape[1] != n for k, n in widths.items()):
                    raise InputError(f"{root}: a data file's columns are not {widths} numbers wide")
                if len(state) < 2:
                    raise InputError(f"{root}: episode {int(episode)} has fewer than two frames")
                if np.ptp(action[:, :6], axis=0).max() == 0.0:
                    raise InputError(f"{root}: episode {int(episode)} never moves (its joint targets are constant)")
                _add_episode(parts, state, goal, action)
                episodes += 1
    joined = {k: np.asarray(v, float) for k, v in parts.items()}
    return Demonstrations(
        joined["tcp"],
        joined["flags"],
        joined["goal"],
        joined["waypoint"],
        joined["kind"].astype(int),
        episodes,
        tuple(map(str, roots)),
    )


def _add_episode(parts: dict, state: np.ndarray, goal: np.ndarray, action: np.ndarray) -> None:
    request = action[:, 6]
    opened = request[0]
    for step in keyframes(state, action):
        k = step.start
        parts["tcp"].append(tool_pose(state[k, :6])[:3, 3])
        closed = bool(np.max(request[: k + 1]) > opened + CLOSED_COUNTS)
        parts["flags"].append([request[k] > opened + CLOSED_COUNTS, closed])
        parts["goal"].append(goal[k])
        if step.waypoint is None:
            parts["waypoint"].append(np.zeros(6))
        else:
            parts["waypoint"].append(waypoint_in_fruit(step.waypoint, goal[k]))
        parts["kind"].append(STEP_KINDS.index(step.kind))


def _layer_shapes(n_in: int, n_out: int, hidden: int, layers: int) -> dict[str, tuple[int, ...]]:
    """The state-dict shapes of `_network`: its Linear layers sit at every other index of the Sequential."""
    widths = [n_in, *[hidden] * layers, n_out]
    shapes = {}
    for i, (width_in, width_out) in enumerate(itertools.pairwise(widths)):
        shapes[f"{2 * i}.weight"], shapes[f"{2 * i}.bias"] = (width_out, width_in), (width_out,)
    return shapes


def _network(n_in: int, n_out: int, hidden: int, layers: int):
    import torch

    blocks, width = [], n_in
    for _ in range(layers):
        blocks += [torch.nn.Linear(width, hidden), torch.nn.SiLU()]
        width = hidden
    return torch.nn.Sequential(*blocks, torch.nn.Linear(width, n_out)).double()


def _scale(values: np.ndarray, floor: float) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) per column, the std at least `floor`: a column that barely varies in the demonstrations (the
    fruit's height over three of them: 0.3 mm) would otherwise turn a millimetre on another fruit into several
    standard deviations, and the first step from home into a straight line."""
    return values.mean(axis=0), np.maximum(values.std(axis=0), floor)


# torch's CPU results follow its kernels (ATEN_CPU_CAPABILITY), MKL's code path and the thread count. Training at
# torch's baseline kernels, in MKL's conditional-numerical-reproducibility mode and on one thread gives the same
# weights on every x86-64 CPU (docs/model.md).
REPRODUCIBLE_TORCH = {
    "ATEN_CPU_CAPABILITY": "default",
    "MKL_CBWR": "COMPATIBLE",
    "OMP_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
}
_EPOCHS_DONE = None  # the training process's shared epoch counter (for the parent's progress bar)


@contextmanager
def _environment(settings: dict[str, str]) -> Iterator[None]:
    saved = {key: os.environ.get(key) for key in settings}
    os.environ.update(settings)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _count_epochs_in(counter) -> None:
    global _EPOCHS_DONE
    _EPOCHS_DONE = counter


def _fit(demos: Demonstrations, config: BCConfig, scales) -> tuple[dict[str, np.ndarray], list[float]]:
    """The training loop (in the training process): the network's weights and the loss at every epoch."""
    import torch

    x_mean, x_std, w_mean, w_std = scales
    torch.manual_seed(config.seed)
    torch.set_num_threads(1)
    generator = np.random.default_rng(config.seed)
    inputs, waypoints = demos.pairs(None, 0.0)
    moves = demos.kind <= STEP_KINDS.index("linear")
    net = _network(len(FEATURE_NAMES), len(OUTPUT_NAMES), config.hidden, config.layers)
    optimiser = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, config.epochs)
    kind = torch.from_numpy(np.tile(demos.kind, config.augment + 1))
    move = torch.from_numpy(np.tile(moves, config.augment + 1))
    target = torch.from_numpy(np.tile((waypoints - w_mean) / w_std, (config.augment + 1, 1)))
    losses = []
    for _ in range(config.epochs):
        drawn = [inputs] + [demos.pairs(generator, PERTURB_POSITION_M)[0] for _ in range(config.augment)]
        x = torch.from_numpy((np.concatenate(drawn) - x_mean) / x_std)
        out_ = net(x)
        loss = torch.nn.functional.cross_entropy(out_[:, 6:], kind)
        loss = loss + torch.nn.functional.mse_loss(out_[move, :6], target[move])
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        schedule.step()
        losses.append(loss.item())
        if _EPOCHS_DONE is not None:
            with _EPOCHS_DONE.get_lock():
                _EPOCHS_DONE.value += 1
    return {name: value.detach().numpy().copy() for name, value in net.state_dict().items()}, losses


def train_bc(demos: Demonstrations, out: Path, config: BCConfig, progress=None) -> dict:
    """Fit the policy to the demonstrations (`read_demonstrations`) and write it to `out`; returns its metadata.
    The fit runs in a fresh process with torch's results pinned (`REPRODUCIBLE_TORCH`)."""
    import safetensors.torch
    import torch

    inputs, waypoints = demos.pairs(None, 0.0)
    x_mean, x_std = _scale(inputs, INPUT_STD_FLOOR)
    moves = demos.kind <= STEP_KINDS.index("linear")
    w_mean, w_std = _scale(waypoints[moves], 1e-3)
    context = multiprocessing.get_context("spawn")
    epochs_done = context.Value("q", 0)
    with _environment(REPRODUCIBLE_TORCH):  # read by the fresh interpreter as torch loads
        pool = ProcessPoolExecutor(1, mp_context=context, initializer=_count_epochs_in, initargs=(epochs_done,))
        future = pool.submit(_fit, demos, config, (x_mean, x_std, w_mean, w_std))
    with pool:
        reported = 0
        while True:
            try:
                state, losses = future.result(timeout=0.2)
                break
            except FuturesTimeout:
                pass
            finally:
                while progress is not None and reported < epochs_done.value:
                    progress()
                    reported += 1
    net = _network(len(FEATURE_NAMES), len(OUTPUT_NAMES), config.hidden, config.layers)
    net.load_state_dict({name: torch.from_numpy(value) for name, value in state.items()})
    predicted = exact.mlp_forward(exact.torch_layers(net), (inputs - x_mean) / x_std)
    kinds_right = float(np.mean(predicted[:, 6:].argmax(axis=1) == demos.kind))
    waypoint_error = np.abs(predicted[moves, :3] * w_std[:3] + w_mean[:3] - waypoints[moves, :3]).max()
    metadata = {
        "format": BC_FORMAT,
        "config": asdict(config),
        "feature_names": list(FEATURE_NAMES),
        "output_names": list(OUTPUT_NAMES),
        "normalisation": {
            "input_mean": x_mean.tolist(),
            "input_std": x_std.tolist(),
            "waypoint_mean": w_mean.tolist(),
            "waypoint_std": w_std.tolist(),
        },
        "training": {
            "episodes": demos.episodes,
            "steps": len(demos.kind),
            "final_loss": losses[-1],
            "kinds_right": kinds_right,  # on the demonstrations' own steps
            "worst_waypoint_error_m": float(waypoint_error),
            "datasets": list(demos.roots),
        },
    }
    with staged_dir(out) as stage:
        atomic_write(stage / WEIGHTS, lambda tmp: safetensors.torch.save_file(net.state_dict(), str(tmp)))
        metadata["files"] = {WEIGHTS: sha256_file(stage / WEIGHTS)}
        metadata = seal(metadata)
        POLICY_METADATA.validate(json.loads(json_text(metadata)), "metadata")  # never write what BCPolicy refuses
        atomic_write_json(stage / "metadata.json", metadata)
    return metadata


def check_policies(policies) -> None:
    """Read every learned policy among `policies` whole (`BCPolicy`): a broken one is refused before a model is
    trained, a campaign starts or a device moves."""
    for policy in policies:
        if policy.learned_dir:
            BCPolicy(Path(policy.learned_dir))


def _policy_files(_metadata: dict) -> set[str]:
    return {WEIGHTS}


class BCPolicy:
    """A trained policy, loaded and checked: its metadata sealed, its weights those the metadata names, every
    number finite."""

    def __init__(self, directory: Path) -> None:
        import safetensors.numpy
        import torch
        from safetensors import SafetensorError

        meta_path, weights = directory / METADATA, directory / WEIGHTS
        meta = read_sealed_dir(
            directory,
            "learned policy",
            BC_FORMAT,
            "train one with `v2f train-bc`",
            _policy_files,
            lambda metadata, path: POLICY_METADATA.validate(metadata, str(path)),
        )
        try:
            config = BCConfig(**meta["config"])
        except InputError as exc:
            raise InputError(f"{meta_path}: {exc}") from None
        norm = {k: np.asarray(v, float) for k, v in meta["normalisation"].items()}
        # The tensors' names and shapes against the network metadata.json describes, before one is built.
        try:
            state = safetensors.numpy.load_file(str(weights))
        except (SafetensorError, OSError) as exc:
            raise InputError(f"{weights}: not a safetensors file ({str(exc).splitlines()[0]})") from None
        expected = _layer_shapes(len(FEATURE_NAMES), len(OUTPUT_NAMES), config.hidden, config.layers)
        if {name: value.shape for name, value in state.items()} != expected:
            raise InputError(f"{weights}: weights do not fit the network in metadata.json (layers and sizes)")
        if not all(value.dtype == np.float64 and np.isfinite(value).all() for value in state.values()):
            raise InputError(f"{weights}: weights are not finite float64 numbers")
        net = _network(len(FEATURE_NAMES), len(OUTPUT_NAMES), config.hidden, config.layers)
        net.load_state_dict({name: torch.from_numpy(value) for name, value in state.items()})
        self.layers, self.norm, self.meta = exact.torch_layers(net), norm, meta

    def act(self, step_features: np.ndarray) -> tuple[str, np.ndarray]:
        """(the step's kind, its waypoint minus the fruit's centre and rotation vector) for `FEATURE_NAMES`."""
        x = (np.asarray(step_features, float).ravel() - self.norm["input_mean"]) / self.norm["input_std"]
        y = exact.mlp_forward(self.layers, x[None])[0]  # not torch's kernels: the same bits on every CPU
        return STEP_KINDS[int(np.argmax(y[6:]))], y[:6] * self.norm["waypoint_std"] + self.norm["waypoint_mean"]


class LearnedController(GraspController):
    """The controller with a learned policy choosing its steps: perception, the set-point, the planners, the
    force-controlled closing (with its force limit) and the re-scan stay the controller's."""

    def __init__(self, *args, learned: BCPolicy, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.learned = learned

    def manipulate(self, target: np.ndarray, setpoint: SetPoint) -> None:
        robot = self.robot
        goal = fruit_goal(self.log.measurement, setpoint)
        self._mark("approach")
        self._open()
        opened = robot.last_request.position
        has_closed = released = False
        for _ in range(MAX_STEPS):
            arm = robot.arm.observe()
            request_closed = robot.last_request.position > opened + CLOSED_COUNTS
            has_closed = has_closed or request_closed
            kind, waypoint = self.learned.act(features(tool_pose(arm.q)[:3, 3], request_closed, has_closed, goal)[0])
            self._event(f"learned step: {kind}")
            holding = has_closed and not released
            if kind == "done":
                if not released:
                    raise Abort("learned policy: done before it released the fruit")
                return
            if kind == "close":
                self.close(setpoint)
                has_closed = True
            elif kind == "open":
                self._mark("release")
                self._open()
                released = True
            else:
                pose = waypoint_pose(waypoint, goal)
                if holding and "lift" not in self.log.phase_times_s:
                    self._mark("lift")
                accel = self.log.transport_accel_m_s2 if holding else self.schedule.motion.free_accel_m_s2
                self._move(kind, pose, accel)
        raise Abort(f"learned policy: not done within {MAX_STEPS} steps")

    def _move(self, kind: str, pose: np.ndarray, accel: float) -> None:
        if kind == "linear":
            self._move_linear(pose, accel, "learned step")
        else:
            self._move_joints_to(pose, "learned step")


def make_controller(robot, model, segmenter, vision, envelope, config, eps_y_prior, policy=None, truth=None):
    """The controller for `policy`: the scripted one, or the learned one for `learned:DIR`."""
    if policy is not None and policy.learned_dir is not None:
        learned = BCPolicy(Path(policy.learned_dir))
        return LearnedController(
            robot, model, segmenter, vision, envelope, config, eps_y_prior, policy, truth, learned=learned
        )
    return GraspController(robot, model, segmenter, vision, envelope, config, eps_y_prior, policy, truth)
