"""`v2f sim`: render a twin scene, export its MJCF, roll out its dm_control environment."""

from __future__ import annotations

import argparse

from v2f.cli.options import (
    add_config,
    add_fruit,
    add_model,
    add_out,
    add_seed,
    add_set,
    add_table_options,
    number,
    table_config,
)
from v2f.errors import InputError
from v2f.io import staged_dir


def add_sim(sub) -> None:
    sim = sub.add_parser("sim", help="the digital twin: render a scene, export its MJCF, roll out its dm_env")
    ssub = sim.add_subparsers(dest="sim_command", required=True)
    render = ssub.add_parser("render", help="stereo RGB, depth, mask and ground truth of one settled scene")
    _add_scene_options(render)
    render.set_defaults(func=cmd_sim_render)
    export = ssub.add_parser("export", help="the assembled scene as a self-contained scene.xml with its assets")
    _add_scene_options(export)
    export.set_defaults(func=cmd_sim_export)
    rollout = ssub.add_parser("rollout", help="episodes of the dm_control grasp environment under a reference policy")
    rollout.add_argument(
        "--policy",
        default="v2f",
        help="a grasp policy of v2f run (v2f, v2f-paper, v2f-least, fixed:<N>, oracle; :p<P> as there; the "
        "scripted grasp holds the fruit at its force) or random (uniform actions)",
    )
    add_model(rollout, "V2F model directory (default: train one into OUT/model)")
    rollout.add_argument("--episodes", type=number(int, 1, 10**5), default=3)
    add_seed(rollout, "draws the fruits, the noise and random actions")
    add_out(rollout, "run directory")
    add_config(rollout, "TOML file with [task], [scene] and [envelope] tables")
    add_set(rollout, "override one setting, e.g. task.time_limit_s=6", metavar="SECTION.KEY=VALUE")
    rollout.set_defaults(func=cmd_sim_rollout)


def _add_scene_options(p: argparse.ArgumentParser) -> None:
    add_fruit(p)
    add_seed(p)
    add_out(p, "directory to write")
    add_table_options(p, "scene", "the twin scene")


def _scene_config(args: argparse.Namespace):
    from v2f.sim.config import SceneConfig

    return table_config(SceneConfig, args, "scene")


def cmd_sim_render(args: argparse.Namespace) -> int:
    from v2f.sim.snapshot import make_twin, render_to_dir

    with staged_dir(args.out) as stage:
        twin = make_twin(_scene_config(args), args.cultivar, args.hydration, args.seed)
        written = render_to_dir(twin, args.seed, stage)
    print(f"wrote {', '.join(p.name for p in written)} to {args.out}")
    return 0


def cmd_sim_export(args: argparse.Namespace) -> int:
    from v2f.sim.snapshot import export_scene, make_twin

    with staged_dir(args.out) as stage:
        twin = make_twin(_scene_config(args), args.cultivar, args.hydration, args.seed)
        path = args.out / export_scene(twin, stage).name
    print(f"wrote {path} and {len(twin.assets)} asset files; open it with: python -m mujoco.viewer --mjcf {path}")
    return 0


def cmd_sim_rollout(args: argparse.Namespace) -> int:
    from v2f.control import env_rollouts as rollouts
    from v2f.control.rollout_sections import rollout_sections
    from v2f.control.runs import load_or_train
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.sim.suite import load

    if args.episodes < 1:
        raise InputError(f"--episodes {args.episodes}: expected at least 1")
    policy = rollouts.check_policy(args.policy)
    if policy is not None and policy.model == "paper" and args.model is None:
        raise InputError(f"--policy {args.policy}: give --model DIR of a paper-faithful model (v2f train --kind paper)")
    parts = rollout_sections(args.config, args.set)
    out = args.out
    model = metadata = model_dir = None
    if policy is not None:
        (model, metadata), model_dir = load_or_train(args.model, out)
        policy.check_model(model)
    with staged_dir(out) as stage:
        env = load(parts["task"], parts["scene"], seed=args.seed)
        results = rollouts.run_env_rollouts(
            env, args.policy, args.episodes, args.seed, model, metadata, parts["envelope"], progress=True
        )
        atomic_write_text(stage / "episodes.csv", rollouts.episodes_csv(results))
        config = rollouts.rollout_config(env, args.policy, args.episodes, args.seed, model_dir, parts["envelope"])
        atomic_write_json(stage / "results.json", {"config": config, "summary": rollouts.summary(results)})
        rollouts.plot_env_rollouts(results, stage / "rollouts.png")
    print(rollouts.episodes_csv(results), end="")
    print(f"wrote {out}: episodes.csv, results.json, rollouts.png")
    return 0
