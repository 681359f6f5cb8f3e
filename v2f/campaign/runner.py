"""Run a campaign's rollouts on a local process pool or a Ray cluster, by one code path, appending each result to
results.jsonl as it finishes; a re-run skips what is there, so a crash or Ctrl-C loses nothing."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import shutil
import socket
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from v2f.campaign.plan import CampaignConfig, Rollout, plan
from v2f.campaign.pool import bind_to_parent, sigterm_interrupts, terminate_workers
from v2f.control import CYCLE_PHASES
from v2f.errors import InputError
from v2f.io import atomic_write, json_text
from v2f.robot.ur10e import CELL_PRESETS, HOME_POSES
from v2f.schema import MAYBE_NUMBER, Format, boolean, integer, nullable, of_dataclass, one_of, optional, text

PHASE_COLUMNS = tuple(f"phase_{name}_s" for name in CYCLE_PHASES)  # the cycle's breakdown in a result row
_MODELS: dict[str, tuple] = {}  # per worker process: model directory -> (model, metadata)
CAMPAIGN_FORMAT = Format("campaign.json", "v2f-campaign/2", of_dataclass(CampaignConfig), "campaign plan")
# One line of results.jsonl per rollout (the campaign's format versions it): the plan's rollout and what happened.
RESULT_ROW = Format(
    "results.jsonl",
    None,
    of_dataclass(Rollout, exclude=("cell", "home"))
    | {"cell": optional(one_of(*CELL_PRESETS)), "home": optional(one_of(*HOME_POSES))}  # rows from before the axes
    | {name: boolean for name in ("success", "slip", "drop", "damage")}
    | {"outcome": text, "mujoco_warnings": nullable(integer(0, 2**31))}
    | {
        name: MAYBE_NUMBER
        for name in (
            "residual_mm",
            "F_set_N",
            "F_y_N",
            "F_slip_N",
            "F_y_true_N",
            "F_y_refined_N",
            "F_y_refined_lower_N",
            "E_star_hat_kPa",
            "E_star_measured_kPa",
            "hold_force_N",
            "force_error_N",
            "slip_margin",
            "bioyield_margin",
            "simulated_slip_mm",
            "transport_accel_m_s2",
            "cycle_time_s",
            "wall_s",
        )
    }
    # Rows from before the breakdown and the in-hand decision lack these.
    | {column: optional(MAYBE_NUMBER) for column in PHASE_COLUMNS}
    | {"probed": optional(boolean)},
    "campaign result row",
)
RESULTS = RESULT_ROW.file


def run_rollout(rollout: Rollout, campaign: CampaignConfig, model_dirs: dict[str, str], out_dir: str) -> dict:
    """One episode of the campaign (runs in a worker) under its policy, on the model that policy starts from
    (`model_dirs`: policy.model -> directory); returns its results row."""
    import torch

    import v2f.sim  # noqa: F401  (GL backend before mujoco)
    from v2f.control.episode import run_episode
    from v2f.control.policy import resolve_policy
    from v2f.control.recorder import RecorderConfig
    from v2f.control.runs import episode_config, save_run
    from v2f.model.artifacts import load_model

    # One thread everywhere: a pool worker and a Ray worker then compute the same floats, bit for bit.
    torch.set_num_threads(1)
    policy = resolve_policy(rollout.policy)
    model_dir = model_dirs[policy.model]
    if model_dir not in _MODELS:
        _MODELS[model_dir] = load_model(Path(model_dir))
    model, metadata = _MODELS[model_dir]
    start = time.perf_counter()
    config = episode_config(rollout.cultivar, rollout.hydration, rollout.seed, None, rollout.overrides(campaign))
    record = RecorderConfig() if campaign.recordings else None
    result = run_episode(config, model, metadata, rescan_deformed=False, policy=policy, record=record)
    if campaign.recordings:
        save_run(result, Path(model_dir), Path(out_dir) / "rollouts" / rollout.rollout_id)
    c, s, r = result.checks, result.log.setpoint, result.log.refinement
    phases = result.log.phase_durations_s
    return {
        **dataclasses.asdict(rollout),
        "outcome": result.log.outcome,
        "probed": result.log.probed,
        "success": c.success,
        "slip": bool(c.slip),
        "drop": bool(c.drop),
        "damage": bool(c.damage),
        "residual_mm": c.residual_mm,
        "F_set_N": s.F_set_N if s else None,
        "F_y_N": s.F_y_N if s else None,
        "F_slip_N": s.F_slip_N if s else None,
        "F_y_true_N": c.bioyield_force_N,
        "F_y_refined_N": r.F_y_posterior_N if r else None,
        "F_y_refined_lower_N": r.F_y_lower_N if r else None,
        "E_star_hat_kPa": r.e_star_hat_pa / 1e3 if r else None,
        "E_star_measured_kPa": r.e_star_pa / 1e3 if r else None,
        "hold_force_N": result.log.hold_force_n or None,
        "force_error_N": (result.log.hold_force_n - s.F_set_N) if s and result.log.hold_force_n else None,
        "slip_margin": c.slip_margin,
        "bioyield_margin": c.bioyield_margin,
        "simulated_slip_mm": c.simulated_slip_mm,
        "transport_accel_m_s2": result.log.transport_accel_m_s2,
        "cycle_time_s": result.log.cycle_time_s,
        **{column: phases.get(name) for name, column in zip(CYCLE_PHASES, PHASE_COLUMNS, strict=True)},
        "mujoco_warnings": c.mujoco_warnings,
        "wall_s": time.perf_counter() - start,
    }


def read_results(path: Path) -> list[dict]:
    """Complete lines of results.jsonl, read only: a torn last line (a crash mid-write) is left out."""
    if not path.is_file():
        return []
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text; the results file is damaged") from None
    rows = []
    for number, line in enumerate(_whole_lines(text).splitlines(), 1):
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            raise InputError(f"{path}: line {number} is not JSON; the results file is damaged") from None
        rows.append(RESULT_ROW.validate(row, f"{path}: line {number}"))
    return rows


def _whole_lines(text: str) -> str:
    return text if not text or text.endswith("\n") else text[: text.rfind("\n") + 1]


def cut_torn_line(path: Path) -> None:
    """Before appending: drop a torn last line, so that the next row starts a line of its own."""
    if path.is_file():
        data = path.read_bytes()
        if data and not data.endswith(b"\n"):
            atomic_write(path, lambda tmp: tmp.write_bytes(data[: data.rfind(b"\n") + 1]))


def append_result(path: Path, row: dict) -> None:
    """One whole line per write (O_APPEND), flushed to disk before the next rollout is counted as done."""
    line = json_text(row, sort_keys=True)
    RESULT_ROW.validate(json.loads(line), f"{path} (row {row.get('rollout_id')!r} as written)")
    data = (line + "\n").encode()
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, data)
        os.fsync(fd)
    finally:
        os.close(fd)


def _local(
    todo: list[Rollout], campaign: CampaignConfig, model_dirs: dict[str, str], out: str, workers: int
) -> Iterator[dict]:
    import multiprocessing

    # One thread per worker, the workers sharing the cores: otherwise OpenBLAS, OpenMP and the software GL
    # (llvmpipe) each start one thread per core in every worker, and 2 workers ran slower than 1 (benchmarks/run.py).
    # The spawned workers read these at start-up; a value the user set is kept.
    for variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "LP_NUM_THREADS"):
        os.environ.setdefault(variable, "1")
    # spawn, not fork: a forked child would inherit the parent's OpenGL and torch state.
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=bind_to_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures = [pool.submit(run_rollout, r, campaign, model_dirs, out) for r in todo]
        for future in as_completed(futures):
            yield future.result()
    except BaseException:
        terminate_workers(pool)
        raise
    finally:
        # On Ctrl-C (or any error) drop what has not started: finished rollouts are already on disk.
        pool.shutdown(wait=True, cancel_futures=True)


def _ray(
    todo: list[Rollout], campaign: CampaignConfig, model_dirs: dict[str, str], out: str, workers: int, address: str
) -> Iterator[dict]:
    try:
        import ray
    except ImportError:
        raise InputError("--ray: Ray is not installed (pip install 'v2f[ray]')") from None
    if not ray.is_initialized():
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(run_rollout)
    pending = [remote.remote(r, campaign, model_dirs, out) for r in todo]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def run_campaign(
    campaign: CampaignConfig,
    out: Path,
    workers: int = 1,
    ray_address: str | None = None,
    limit: int | None = None,
    progress: bool = True,
) -> list[dict]:
    """Run what is left of the campaign; returns all its rows. `limit` stops after that many new rollouts."""

    if workers < 1:
        raise InputError(f"--workers: must be at least 1, got {workers}")
    if limit is not None and limit < 0:
        raise InputError(f"--limit: must be a number of rollouts >= 0, got {limit}")
    if ray_address not in (None, "local", "auto"):
        check_ray_address(ray_address)
    recorded = out / "campaign.json"
    config_json = dataclasses.asdict(campaign)
    if recorded.is_file() and CAMPAIGN_FORMAT.read(recorded) != json.loads(json.dumps(config_json)):
        raise InputError(f"{out}: holds another campaign's results (campaign.json differs); use a new --out")
    with _removed_unless_started(out):
        return _run(campaign, out, config_json, workers, ray_address, limit, progress)


def _run(campaign, out, config_json, workers, ray_address, limit, progress) -> list[dict]:
    from tqdm import tqdm

    from v2f.control.learned import check_policies
    from v2f.control.policy import resolve_policy
    from v2f.control.runs import load_or_train, train_default_model
    from v2f.model.v2f_model import V2FModel

    check_policies(resolve_policy(name) for name in campaign.policies)  # before a model is trained for them
    out.mkdir(parents=True, exist_ok=True)
    CAMPAIGN_FORMAT.write(out / CAMPAIGN_FORMAT.file, config_json)
    _, model_dir = load_or_train(None, out)
    model_dirs = {"proposed": str(model_dir)}
    if any(resolve_policy(name).model == "paper" for name in campaign.policies):
        paper = out / "model-paper"  # the paper-faithful model, on the same lab data as the proposed one
        if not (paper / "metadata.json").is_file():
            train_default_model(paper, alpha=V2FModel().alpha)
        model_dirs["paper"] = str(paper)
    results_path = out / RESULTS
    rows = read_results(results_path)
    cut_torn_line(results_path)
    done = {row["rollout_id"] for row in rows}
    todo = [r for r in plan(campaign) if r.rollout_id not in done]
    if limit is not None:
        todo = todo[:limit]
    if ray_address:
        stream = _ray(todo, campaign, model_dirs, str(out), workers, ray_address)
    else:
        stream = _local(todo, campaign, model_dirs, str(out), workers)
    with sigterm_interrupts():
        for row in tqdm(stream, total=len(todo), desc=campaign.name, disable=not progress):
            append_result(results_path, row)
            rows.append(row)
    return rows


@contextlib.contextmanager
def _removed_unless_started(out: Path) -> Iterator[None]:
    """A campaign that fails before its first result leaves `out` as it found it: what it added there (its
    campaign.json, the model and its dataset) is removed, so that the fixed config can start afresh. Once a result
    is on disk (results.jsonl exists), everything stays, for the resume."""
    before = set(out.iterdir()) if out.is_dir() else None
    try:
        yield
    except BaseException:
        if not (out / RESULTS).is_file():
            for path in [out] if before is None else sorted(set(out.iterdir()) - before):
                if path.is_dir():
                    shutil.rmtree(path, ignore_errors=True)
                else:
                    path.unlink(missing_ok=True)
        raise


def check_ray_address(address: str, timeout_s: float = 5.0) -> None:
    """A HOST:PORT that takes a TCP connection within `timeout_s`: else one line now, where Ray would retry for
    minutes."""
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise InputError(f"--ray {address}: expected local, auto or HOST:PORT (the cluster's GCS address)")
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise InputError(f"--ray {address}: no Ray cluster answers there ({exc.strerror or exc})") from None
