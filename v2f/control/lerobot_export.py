"""Recorded episodes as a LeRobotDataset v3.0: `v2f export lerobot RUN_DIR... --out DIR`.

The layout is lerobot 0.4's (codebase v3.0): `meta/info.json`, `meta/stats.json`, `meta/tasks.parquet`,
`meta/episodes/chunk-000/file-000.parquet`, `data/chunk-000/file-000.parquet` and one H.264 video of the left camera,
`videos/observation.images.left/chunk-000/file-000.mp4`, the episodes one after another. Each frame's image is the
camera's latest at that instant (the camera runs slower than the recording). lerobot's own `LeRobotDataset` reads it
from `root=` with no hub (tests/test_lerobot_export.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from v2f.control.recorder import ACTION_NAMES, GOAL_NAMES, IMAGE_SIZE, STATE_NAMES, Recording, load_recording
from v2f.errors import InputError
from v2f.io import staged_dir
from v2f.schema import FINITE, Format, integer, json_value, mapping, nullable, number, one_of, optional, sized, text

CODEBASE_VERSION = "v3.0"
VIDEO_KEY = "observation.images.left"
GOAL_KEY = "observation.environment_state"  # lerobot's name for what is observed of the task: the perceived fruit
TASK = "pick the date from the pick stand and place it on the place stand without bruising it"
CHUNKS_SIZE, DATA_FILE_MB, VIDEO_FILE_MB = 1000, 100, 200  # lerobot's defaults
FILE = "chunk-000/file-000"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)


_FEATURE = {
    "dtype": one_of("float32", "float64", "int64", "bool", "string", "video", "image"),
    "shape": sized(integer(1, 10**6), 1, 4),
    "names": nullable([text]),
    "info": optional(mapping(text, json_value)),
}
STAT_NAMES = ("min", "max", "mean", "std", "count", *(f"q{round(q * 100):02d}" for q in QUANTILES))


def _array(v) -> str | None:
    """A non-empty list of finite numbers, or of such lists (an image's per-channel (3, 1, 1))."""
    if not isinstance(v, list) or not v:
        return f"expected a non-empty list of numbers, got {v!r:.40}"
    return next((p for x in v if (p := _array(x) if isinstance(x, list) else FINITE(x))), None)


STATS_FORMAT = Format("stats.json", None, mapping(text, {name: _array for name in STAT_NAMES}), "LeRobot statistics")
INFO_FORMAT = Format(
    "info.json",
    CODEBASE_VERSION,
    {
        "robot_type": text,
        "total_episodes": integer(0, 10**7),
        "total_frames": integer(0, 10**10),
        "total_tasks": integer(0, 10**6),
        "chunks_size": integer(1, 10**6),
        "data_files_size_in_mb": number(0.0, 1e6, low_open=True),
        "video_files_size_in_mb": number(0.0, 1e6, low_open=True),
        "fps": number(0.0, 1000.0, low_open=True),
        "splits": mapping(text, text),
        "data_path": text,
        "video_path": nullable(text),
        "features": mapping(text, _FEATURE),
        "v2f_sources": [text],
        "v2f_left_out": integer(0, 10**9),
    },
    "LeRobot dataset info",
    version_key="codebase_version",
)


def _features(height: int, width: int, fps: int, video: bool) -> dict:
    def vector(names) -> dict:
        return {"dtype": "float32", "shape": [len(names)], "names": list(names)}

    scalar = {"shape": [1], "names": None}
    camera = {
        "dtype": "video",
        "shape": [height, width, 3],
        "names": ["height", "width", "channels"],
        "info": {
            "video.height": height,
            "video.width": width,
            "video.codec": "h264",
            "video.pix_fmt": "yuv420p",
            "video.is_depth_map": False,
            "video.fps": fps,
            "video.channels": 3,
            "has_audio": False,
        },
    }
    return {
        "observation.state": vector(STATE_NAMES),
        GOAL_KEY: vector(GOAL_NAMES),
        "action": vector(ACTION_NAMES),
        **({VIDEO_KEY: camera} if video else {}),
        "timestamp": {"dtype": "float32", **scalar},
        "frame_index": {"dtype": "int64", **scalar},
        "episode_index": {"dtype": "int64", **scalar},
        "index": {"dtype": "int64", **scalar},
        "task_index": {"dtype": "int64", **scalar},
    }


def _stats(values: np.ndarray) -> dict:
    """lerobot's per-feature statistics over axis 0 (images: per channel, shaped (3, 1, 1), in [0, 1])."""
    image = values.ndim == 4
    data = values.astype(np.float64) / 255.0 if image else values.astype(np.float64)
    axes = (0, 1, 2) if image else 0

    def shaped(x: np.ndarray) -> list:
        return x.reshape(3, 1, 1).tolist() if image else np.atleast_1d(x).tolist()

    stats = {
        "min": shaped(data.min(axis=axes)),
        "max": shaped(data.max(axis=axes)),
        "mean": shaped(data.mean(axis=axes)),
        "std": shaped(data.std(axis=axes)),
        "count": [len(values)],
    }
    for q in QUANTILES:
        stats[f"q{round(q * 100):02d}"] = shaped(np.quantile(data, q, axis=axes))
    return stats


def _encode_video(frames: np.ndarray, fps: int, path: Path) -> None:
    """H.264, yuv420p, one frame per recorded instant."""
    import av

    with av.open(str(path), "w") as container:
        stream = container.add_stream("h264", rate=fps)
        stream.height, stream.width = frames.shape[1:3]
        stream.pix_fmt = "yuv420p"
        for frame in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


def _check(recordings: list[Recording]) -> tuple[int, bool]:
    """(fps, whether there is video): one whole rate, and camera frames in every recording or in none."""
    rates = {r.fps for r in recordings}
    if len(rates) != 1 or not float(next(iter(rates))).is_integer():
        raise InputError(f"export: the recordings' rates differ or are not whole frames per second: {sorted(rates)}")
    cameras = {len(r.images) > 0 for r in recordings}
    if len(cameras) != 1:
        without = ", ".join(str(r.directory) for r in recordings if not len(r.images))
        raise InputError(f"export: {without} recorded no camera frames and the others did: export them apart")
    return int(next(iter(rates))), cameras.pop()


def _episode_row(episode: int, start: int, r: Recording, frames: np.ndarray | None, fps: int) -> dict:
    """One row of meta/episodes: where the episode's frames and video lie, and its statistics."""
    n = len(r.time_s)
    row = {
        "episode_index": episode,
        "tasks": [TASK],
        "length": n,
        "data/chunk_index": 0,
        "data/file_index": 0,
        "dataset_from_index": start,
        "dataset_to_index": start + n,
    }
    features = [("observation.state", r.state), (GOAL_KEY, r.goal), ("action", r.action)]
    if frames is not None:
        row |= {
            f"videos/{VIDEO_KEY}/chunk_index": 0,
            f"videos/{VIDEO_KEY}/file_index": 0,
            f"videos/{VIDEO_KEY}/from_timestamp": start / fps,
            f"videos/{VIDEO_KEY}/to_timestamp": (start + n) / fps,
        }
        features.append((VIDEO_KEY, frames))
    row |= {"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0}
    return row | {f"stats/{key}/{stat}": value for key, values in features for stat, value in _stats(values).items()}


def recorded_nothing(run_dir: Path) -> bool:
    """A run directory without a recording of its own: a refused fruit (nothing moved) or a run with --no-record."""
    return (run_dir / "run.json").is_file() and not any(
        (run_dir / name).exists() for name in ("recording.json", "recording.npz")
    )


def run_directories(paths: list[Path]) -> list[Path]:
    """`paths` with each campaign directory (campaign.json and rollouts/, recorded with `recordings = true`) in
    place of its rollouts' run directories, in their order."""
    expanded = []
    for path in paths:
        campaign = (path / "campaign.json").is_file() and (path / "rollouts").is_dir()
        expanded += sorted(p for p in (path / "rollouts").iterdir() if p.is_dir()) if campaign else [path]
    return expanded


def export_lerobot(paths: list[Path], out: Path) -> dict:
    """Write the recordings of the run (or campaign) directories `paths` (in order; run directories that recorded
    nothing are left out) as one dataset in `out`; returns its info.json, with "v2f_left_out": how many were."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    every = run_directories(paths)
    run_dirs = [d for d in every if not recorded_nothing(d)]
    if not run_dirs:
        raise InputError("export: none of the run directories holds a recording (refused fruits record nothing)")
    recordings = [load_recording(d) for d in run_dirs]
    fps, video = _check(recordings)
    features = _features(*IMAGE_SIZE, fps, video)
    frames = [r.images[r.image_index] for r in recordings] if video else None
    columns: dict[str, list] = {k: [] for k in ("timestamp", "frame_index", "episode_index", "index", "task_index")}
    episodes, start = [], 0
    for episode, r in enumerate(recordings):
        n = len(r.time_s)
        columns["timestamp"].append((np.arange(n) / fps).astype(np.float32))  # lerobot checks them against fps
        columns["frame_index"].append(np.arange(n))
        columns["episode_index"].append(np.full(n, episode))
        columns["index"].append(np.arange(start, start + n))
        columns["task_index"].append(np.zeros(n, np.int64))
        episodes.append(_episode_row(episode, start, r, frames[episode] if video else None, fps))
        start += n
    vectors_of = {
        key: np.concatenate([getattr(r, field) for r in recordings])
        for key, field in (("observation.state", "state"), (GOAL_KEY, "goal"), ("action", "action"))
    }
    info = {
        "robot_type": "ur10e_robotiq_2f85",
        "total_episodes": len(recordings),
        "total_frames": start,
        "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": VIDEO_FILE_MB,
        "fps": fps,
        "splits": {"train": f"0:{len(recordings)}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4" if video else None,
        "features": features,
        "v2f_sources": [str(d) for d in run_dirs],
        "v2f_left_out": len(every) - len(run_dirs),
    }

    def vectors(values: np.ndarray) -> pa.Array:
        flat = pa.array(values.astype(np.float32).ravel(), pa.float32())
        return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])

    table = pa.table(
        {**{k: vectors(v) for k, v in vectors_of.items()}, **{k: np.concatenate(v) for k, v in columns.items()}}
    )
    hf = {k: {"dtype": v["dtype"], "_type": "Value"} for k, v in features.items() if v["dtype"] != "video"}
    for key in vectors_of:
        hf[key] = {
            "feature": {"dtype": "float32", "_type": "Value"},
            "length": features[key]["shape"][0],
            "_type": "List",
        }
    table = table.replace_schema_metadata({"huggingface": json.dumps({"info": {"features": hf}})})
    stats = {key: _stats(values) for key, values in vectors_of.items()}
    stats |= {key: _stats(np.concatenate(values)) for key, values in columns.items()}
    with staged_dir(out) as stage:
        for sub in ("data", "meta/episodes"):
            (stage / sub / FILE).parent.mkdir(parents=True)
        pq.write_table(table, stage / f"data/{FILE}.parquet")
        pd.DataFrame(episodes).to_parquet(stage / f"meta/episodes/{FILE}.parquet", index=False)
        pd.DataFrame({"task_index": [0]}, index=[TASK]).to_parquet(stage / "meta/tasks.parquet")
        if video:
            (stage / f"videos/{VIDEO_KEY}/{FILE}").parent.mkdir(parents=True)
            _encode_video(np.concatenate(frames), fps, stage / f"videos/{VIDEO_KEY}/{FILE}.mp4")
            stats[VIDEO_KEY] = _stats(np.concatenate(frames))
        STATS_FORMAT.write(stage / "meta" / STATS_FORMAT.file, stats)
        INFO_FORMAT.write(stage / "meta" / INFO_FORMAT.file, info)
    return INFO_FORMAT.stamped(info)
