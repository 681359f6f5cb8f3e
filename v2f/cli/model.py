"""`v2f train`, `cv`, `ablate-alpha` and `predict`: fit, evaluate and query the V2F model."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from v2f.cli.options import (
    add_config,
    add_model,
    add_out,
    add_quiet,
    add_seed,
    add_table_options,
    number,
    table_config,
)
from v2f.io import json_text, staged_dir
from v2f.model.ablation_plan import MAX_MEMBERS, MAX_SEEDS


def add_train(sub) -> None:
    train = sub.add_parser("train", help="fit the V2F model and save its artifacts")
    _add_fit_options(train, "model directory")
    train.add_argument(
        "--members", type=number(int, 1, MAX_MEMBERS), default=5, help="ensemble size of the paper model's uncertainty"
    )
    train.add_argument(
        "--kind",
        choices=("proposed", "paper"),
        default="proposed",
        help="V2F (proposed, default) or V2F as published (paper)",
    )
    train.set_defaults(func=cmd_train)


def add_cv(sub) -> None:
    cv = sub.add_parser("cv", help="Table I: V2F against the 12 baselines under GroupKFold")
    _add_fit_options(cv, "run directory")
    add_quiet(cv)
    cv.set_defaults(func=cmd_cv)


def add_ablate_alpha(sub) -> None:
    ablate = sub.add_parser("ablate-alpha", help="CV R2 against the physics-loss weight alpha")
    ablate.add_argument("--data", type=Path, required=True)
    ablate.add_argument("--alphas", help="comma-separated (default 0,0.1,...,1)")
    ablate.add_argument("--seeds", type=number(int, 1, MAX_SEEDS), help="number of seeds (default 3)")
    add_seed(ablate, "first seed (default 0)", default=None)
    ablate.add_argument("--members", type=number(int, 1, MAX_MEMBERS), help="ensemble members per fit (default 1)")
    add_config(ablate, "TOML with an [ablation] table (experiments/alpha_ablation.toml)")
    add_out(ablate)
    add_quiet(ablate)
    ablate.set_defaults(func=cmd_ablate_alpha)


def add_predict(sub) -> None:
    predict = sub.add_parser("predict", help="safe grasp force set-point for one fruit, as JSON")
    add_model(predict, help=None, required=True)
    predict.add_argument("--cultivar", required=True)
    predict.add_argument("--hydration", required=True)
    predict.add_argument("--y0", type=number(float, 0, 100, low_open=True), help="width Y0 (cm)")
    predict.add_argument("--z0", type=number(float, 0, 100, low_open=True), help="length Z0 (cm)")
    predict.add_argument("--a0", type=number(float, 0, 10**4, low_open=True), help="projected area A0 (cm^2)")
    predict.add_argument(
        "--eps-y",
        type=number(float, 0, 100, low_open=True),
        help="strain at bioyield (percent); default: the training prior",
    )
    predict.add_argument("--measurement", type=Path, help="JSON from `v2f vision measure` (Y0_cm, Z0_cm, A0_cm2)")
    add_table_options(predict, "envelope", "the grasp envelope")
    predict.set_defaults(func=cmd_predict)


def _add_fit_options(p: argparse.ArgumentParser, out_help: str) -> None:
    p.add_argument("--data", type=Path, required=True, help="dataset CSV")
    add_out(p, out_help)
    p.add_argument("--alpha", type=number(float, 0, 1), default=0.2, help="weight of the physics loss")
    add_seed(p)


def _data_hash(path: Path) -> str:
    from v2f.io import sha256_file

    return sha256_file(path)


def cmd_train(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import load_dataset
    from v2f.model.artifacts import save_model
    from v2f.model.evaluate import check_groups
    from v2f.model.proposed import V2FProposed
    from v2f.model.v2f_model import V2FModel

    frame = load_dataset(args.data)
    check_groups(frame)
    if args.kind == "paper":
        model = V2FModel(alpha=args.alpha, seed=args.seed, n_members=args.members).fit(frame)
        what = f"V2F (paper; alpha {args.alpha}, {args.members} members)"
    else:
        model = V2FProposed(seed=args.seed).fit(frame)
        what = f"V2F (proposed; chosen alpha {model.alpha_:.2f}, Stage 3 {list(model.hidden_) or 'off'})"
    data = {"path": str(args.data), "sha256": _data_hash(args.data), "rows": len(frame)}
    with staged_dir(args.out) as stage:
        save_model(model, stage, {"data": data})
    print(f"trained {what}, seed {args.seed}, on {len(frame)} samples -> {args.out}")
    return 0


def write_evaluation(evaluation, out: Path, meta: dict) -> None:
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.model.evaluate import PROPOSED, table1_markdown
    from v2f.plots import plot_fold_summary

    table = evaluation.table
    atomic_write_text(out / "table1.csv", table.to_csv(index=False, float_format="%.4f"))
    atomic_write_text(out / "folds.csv", evaluation.folds.to_csv(index=False, float_format="%.4f"))
    atomic_write_text(out / "table1.md", table1_markdown(evaluation))
    atomic_write_json(
        out / "results.json",
        {
            **meta,
            "holdout_groups": evaluation.holdout_groups,
            "interval_calibration": evaluation.calibration,
            "warnings": evaluation.warnings,
            "seconds_per_model": evaluation.seconds,
            "table1": table.to_dict(orient="records"),
        },
    )
    plot_fold_summary(evaluation.folds, PROPOSED, out / "fold_summary.png")


def cmd_cv(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import load_dataset
    from v2f.model.evaluate import evaluate, table1_markdown

    out = args.out
    with staged_dir(out) as stage:
        frame = load_dataset(args.data)
        evaluation = evaluate(frame, alpha=args.alpha, seed=args.seed, progress=not args.quiet)
        meta = {"data": str(args.data), "data_sha256": _data_hash(args.data), "alpha": args.alpha, "seed": args.seed}
        write_evaluation(evaluation, stage, meta)
    print(table1_markdown(evaluation, with_folds=False), end="")
    print(f"wrote {out}/table1.csv, table1.md, folds.csv, results.json, fold_summary.png")
    return 0


def cmd_ablate_alpha(args: argparse.Namespace) -> int:
    from v2f.io import atomic_write_json, atomic_write_text
    from v2f.lab.dataset import load_dataset
    from v2f.model.ablation import ablate_alpha, summarise
    from v2f.model.ablation_plan import ablation_plan
    from v2f.plots import plot_alpha_ablation

    plan = ablation_plan(args.config, args.alphas, args.seeds, args.members, args.seed)
    out = args.out
    with staged_dir(out) as stage:
        frame = load_dataset(args.data)
        runs = ablate_alpha(frame, plan.alphas, plan.seeds, n_members=plan.members, progress=not args.quiet)
        summary = summarise(runs)
        atomic_write_text(stage / "ablation_runs.csv", runs.to_csv(index=False, float_format="%.4f"))
        atomic_write_text(stage / "ablation.csv", summary.to_csv(index=False, float_format="%.4f"))
        atomic_write_json(
            stage / "ablation.json",
            {
                "data": str(args.data),
                "data_sha256": _data_hash(args.data),
                "seeds": plan.seeds,
                "members": plan.members,
                "summary": summary.to_dict(orient="records"),
            },
        )
        plot_alpha_ablation(summary, stage / "alpha_ablation.png")
    print(summary.round(4).to_string(index=False))
    print(f"wrote {out}/ablation.csv, ablation_runs.csv, ablation.json, alpha_ablation.png")
    return 0


def cmd_predict(args: argparse.Namespace) -> int:
    from v2f.model.artifacts import load_model
    from v2f.model.query import query_row
    from v2f.model.setpoint import GraspEnvelopeConfig, compute_setpoint
    from v2f.vision.io import read_measurement

    model, metadata = load_model(args.model)
    row = query_row(
        args.cultivar,
        args.hydration,
        read_measurement(args.measurement) if args.measurement is not None else None,
        args.y0,
        args.z0,
        args.a0,
        args.eps_y,
        metadata.get("eps_y_prior"),
    )
    envelope = table_config(GraspEnvelopeConfig, args, "envelope")
    setpoint = compute_setpoint(model, row, envelope, eps_y_from_prior=args.eps_y is None)
    print(json_text(setpoint.to_json(), indent=2))
    if not setpoint.feasible:
        print(f"v2f: refused: {setpoint.reason}", file=sys.stderr)
        return 3
    return 0
