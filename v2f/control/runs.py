"""Run directories for episodes: `v2f run`, `v2f replay`, `v2f demo`.

A run directory holds run.json (the episode's whole configuration, its seed and the model it used), result.json
(the controller's log and the checks), states.npz (the full MuJoCo state at the recording rate) and episode.rrd.
Replaying re-runs the same configuration and compares the states bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile
from pathlib import Path

import numpy as np

from v2f.config import MAX_SEED, build_config, build_sections, ranged
from v2f.control.checks import CHECKS_SCHEMA
from v2f.control.controller import LOG_SCHEMA, ControllerConfig
from v2f.control.episode import EPISODE_SCHEMA, EpisodeConfig, EpisodeResult, run_episode
from v2f.errors import InputError
from v2f.io import atomic_write, atomic_write_json, json_text
from v2f.lab.priors import check_group
from v2f.model.setpoint import GraspEnvelopeConfig
from v2f.schema import MAYBE_NUMBER, Format, boolean, text
from v2f.sim.config import SceneConfig
from v2f.vision.config import VisionConfig

RUN_FORMAT = Format(
    "run.json",
    "v2f-run/1",
    {"episode": EPISODE_SCHEMA, "model": text, "policy": text},
    "run record",
)
RESULT_FORMAT = Format(
    "result.json",
    "v2f-result/2",
    {
        "config": EPISODE_SCHEMA,
        "log": LOG_SCHEMA,
        "checks": CHECKS_SCHEMA,
        "table_row": {
            "cultivar": text,
            "hydration": text,
            "area_cm2": MAYBE_NUMBER,
            "predicted_force_N": MAYBE_NUMBER,
            "residual_mm": MAYBE_NUMBER,
            "slip_margin": MAYBE_NUMBER,
            "bioyield_margin": MAYBE_NUMBER,
            "success": boolean,
        },
    },
    "episode result",
)

SECTIONS = {
    "scene": SceneConfig,
    "vision": VisionConfig,
    "envelope": GraspEnvelopeConfig,
    "controller": ControllerConfig,
}


def episode_config(
    cultivar: str, hydration: str, seed: int, toml: Path | None = None, overrides: list[str] | None = None
) -> EpisodeConfig:
    """The episode's configuration: defaults, then the TOML file's sections, then `section.key=value` overrides."""
    check_group(cultivar, hydration)
    defaults = EpisodeConfig()
    parts = build_sections({name: getattr(defaults, name) for name in SECTIONS}, toml, overrides)
    return EpisodeConfig(cultivar=cultivar, hydration=hydration, seed=seed, **parts)


def config_from_json(data: dict, source: str = "episode") -> EpisodeConfig:
    """The episode a run.json records, read as strictly as a TOML config: every section typed and validated, the
    cultivar and hydration known, the seed a whole number in range (not 1.5, not true)."""
    if not isinstance(data, dict):
        raise InputError(f"{source}: expected an object, got {type(data).__name__}")
    missing = [key for key in ("cultivar", "hydration", "seed", *SECTIONS) if key not in data]
    if missing:
        raise InputError(f"{source}: missing {', '.join(missing)}")
    for key in ("cultivar", "hydration"):
        if not isinstance(data[key], str):
            raise InputError(f"{source}: {key}: expected a string, got {data[key]!r}")
    check_group(data["cultivar"], data["hydration"], source)
    if isinstance(data["seed"], bool) or not isinstance(data["seed"], int):
        raise InputError(f"{source}: seed: expected a whole number, got {data['seed']!r}")
    seed = ranged(f"{source}: seed", data["seed"], int, 0, MAX_SEED)
    sections = {}
    for name, cls in SECTIONS.items():
        if not isinstance(data[name], dict):
            raise InputError(f"{source}: {name}: expected an object, got {type(data[name]).__name__}")
        sections[name] = build_config(cls, data[name], None, f"{source}: {name}")
    return EpisodeConfig(cultivar=data["cultivar"], hydration=data["hydration"], seed=seed, **sections)


def train_default_model(directory: Path, n: int = 500, seed: int = 0, alpha: float | None = None):
    """The demo's model: the lab's dataset of `n` fruits, V2F (proposed; the paper's with an `alpha`) fitted on it."""
    from v2f.io import atomic_write_text
    from v2f.lab.compression import CompressionTestConfig
    from v2f.lab.dataset import dataset_metadata, make_dataset, to_csv_text
    from v2f.model.artifacts import load_model, save_model, sha256_file
    from v2f.model.proposed import V2FProposed
    from v2f.model.v2f_model import V2FModel

    frame = make_dataset(n, seed, CompressionTestConfig(), progress=True)
    data = directory.parent / "dataset.csv"
    atomic_write_text(data, to_csv_text(frame))
    atomic_write_json(data.with_suffix(".csv.meta.json"), dataset_metadata(n, seed, CompressionTestConfig()))
    model = V2FProposed(seed=seed) if alpha is None else V2FModel(alpha=alpha, seed=seed)
    save_model(
        model.fit(frame), directory, {"data": {"path": str(data), "sha256": sha256_file(data), "rows": len(frame)}}
    )
    return load_model(directory)


def load_or_train(model_dir: Path | None, out: Path):
    from v2f.model.artifacts import load_model

    if model_dir is not None:
        return load_model(model_dir), model_dir
    directory = out / "model"
    if (directory / "metadata.json").is_file():
        return load_model(directory), directory
    return train_default_model(directory), directory


def save_run(result: EpisodeResult, model_dir: Path, out: Path, recording: bool = True) -> None:
    out.mkdir(parents=True, exist_ok=True)
    RUN_FORMAT.write(
        out / "run.json",
        {"episode": dataclasses.asdict(result.config), "model": str(model_dir), "policy": result.log.policy},
    )
    RESULT_FORMAT.write(out / "result.json", result.to_json())
    times = np.array([s.time_s for s in result.world.samples])
    states = np.stack([s.state for s in result.world.samples])
    atomic_write(out / "states.npz", lambda tmp: np.savez_compressed(tmp.open("wb"), time_s=times, state=states))
    if result.recorder is not None:
        result.recorder.save(out, result.recording_meta())
    if recording:
        from v2f.viz.rerun_log import write_recording

        write_recording(out / "episode.rrd", {result.config.cultivar: result})


def replay(run_dir: Path) -> tuple[bool, str]:
    """Re-run a recorded episode; (identical, message)."""
    from v2f.model.artifacts import load_model

    try:
        with np.load(run_dir / "states.npz", allow_pickle=False) as npz:
            recorded = {"time_s": npz["time_s"], "state": npz["state"]}
    except FileNotFoundError:
        raise InputError(f"{run_dir}: not a run directory (states.npz missing)") from None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise InputError(f"{run_dir / 'states.npz'}: damaged ({type(exc).__name__})") from None
    run, result_json = (_read(run_dir, f) for f in (RUN_FORMAT, RESULT_FORMAT))
    where = run_dir / "run.json"
    episode = config_from_json(run["episode"], f"{where}: episode")
    from v2f.control.policy import resolve_policy

    model, metadata = load_model(Path(run["model"]))
    policy = resolve_policy(run["policy"], f"{where}: policy")
    result = run_episode(episode, model, metadata, policy=policy)
    states = np.stack([s.state for s in result.world.samples])
    if states.shape != recorded["state"].shape:
        return False, f"different length: {states.shape[0]} states against {recorded['state'].shape[0]} recorded"
    if not np.array_equal(states, recorded["state"]):
        first = int(np.argmax(np.any(states != recorded["state"], axis=1)))
        return False, f"states differ from t = {recorded['time_s'][first]:.3f} s on"
    fresh = json.loads(json_text(result.to_json()))  # as save_run wrote it
    for data in (fresh, result_json):  # wall-clock times are the one thing a replay cannot repeat
        data["log"].pop("wall_times_s", None)
    if fresh != result_json:
        differing = sorted(k for k in fresh["checks"] if fresh["checks"][k] != result_json["checks"].get(k))
        return False, f"states agree but the result differs (checks: {', '.join(differing) or 'none'})"
    return True, f"identical: {states.shape[0]} states and the result, bit for bit"


def _read(run_dir: Path, format_: Format) -> dict:
    path = run_dir / format_.file
    if not path.is_file():
        raise InputError(f"{run_dir}: not a run directory ({format_.file} missing)")
    return format_.read(path)


def table3_csv(rows: list[dict]) -> str:
    keys = [
        "cultivar",
        "hydration",
        "area_cm2",
        "predicted_force_N",
        "residual_mm",
        "slip_margin",
        "bioyield_margin",
        "success",
    ]
    return "\n".join([",".join(keys)] + [",".join(str(r[k]) for k in keys) for r in rows]) + "\n"
