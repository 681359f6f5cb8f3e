"""`v2f vision`: measure a date in images, train Mask R-CNN on twin renders, score the segmenters."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.cli.options import add_config, add_out, add_seed, add_set, number, table_config
from v2f.errors import InputError
from v2f.io import json_text


def add_vision(sub) -> None:
    vision = sub.add_parser("vision", help="segment, refine and measure a date from images")
    vsub = vision.add_subparsers(dest="vision_command", required=True)
    measure = vsub.add_parser("measure", help="Y0, Z0, A0, V0 of the date in an image, as JSON")
    measure.add_argument("--left", type=Path, required=True, help="left (reference) RGB image")
    measure.add_argument("--right", type=Path, help="right image of a rectified pair: depth by StereoSGBM")
    measure.add_argument("--depth", type=Path, help="depth of the left image (.npy, metres along the optical axis)")
    measure.add_argument("--intrinsics", type=Path, required=True, help="intrinsics.json (v2f sim render writes one)")
    _add_vision_options(measure)
    measure.set_defaults(func=cmd_vision_measure)
    vtrain = vsub.add_parser("train", help="train Mask R-CNN on twin renders and their ground-truth masks")
    vtrain.add_argument("--n-images", type=number(int, 2, 10**5), default=200)
    vtrain.add_argument("--epochs", type=number(int, 1, 10**5), default=100)
    add_out(vtrain, "checkpoint directory")
    vtrain.add_argument("--backbone", default="resnet50", help="resnet50 (the paper's) or resnet18 (lighter)")
    vtrain.add_argument("--batch-size", type=number(int, 1, 256), default=2)
    vtrain.add_argument("--lr", type=number(float, 0, 1, low_open=True), default=0.001)
    vtrain.add_argument(
        "--patience", type=number(int, 0, 10**5), default=5, help="early stopping: epochs without improvement"
    )
    vtrain.add_argument(
        "--scale", type=number(float, 0.05, 1, low_open=True), default=1.0, help="resize the renders by this factor"
    )
    add_seed(vtrain)
    vtrain.add_argument("--init-weights", type=Path, help="a local state dict to start from (e.g. COCO)")
    vtrain.set_defaults(func=cmd_vision_train)
    veval = vsub.add_parser("eval", help="score the segmenters on fresh twin renders against ground truth")
    veval.add_argument("--n", type=number(int, 1, 10**5), default=100, help="number of scenes")
    add_seed(veval)
    veval.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_out(veval, "also write the per-scene rows as CSV", required=False, kind="file")
    _add_vision_options(veval)
    veval.set_defaults(func=cmd_vision_eval)


def _add_vision_options(p: argparse.ArgumentParser) -> None:
    add_config(p, "TOML file; its [vision] table sets the pipeline")
    add_set(p, "override one setting")


def _vision_config(args: argparse.Namespace):
    from v2f.vision.config import VisionConfig

    return table_config(VisionConfig, args, "vision")


def cmd_vision_measure(args: argparse.Namespace) -> int:
    from v2f.vision.io import read_depth, read_intrinsics, read_rgb
    from v2f.vision.measure import stereo_depth
    from v2f.vision.pipeline import measure_frame
    from v2f.vision.segmenters import make_segmenter

    config = _vision_config(args)
    intrinsics = read_intrinsics(args.intrinsics)
    left = read_rgb(args.left)
    if args.depth is not None:
        depth = read_depth(args.depth)
    elif args.right is not None:
        right = read_rgb(args.right)
        if right.shape != left.shape:
            raise InputError(f"{args.right}: size {right.shape[1]}x{right.shape[0]} differs from the left image's")
        depth = stereo_depth(left, right, intrinsics)
    else:
        raise InputError("--right or --depth: one is needed for metric size")
    detections = measure_frame(left, depth, intrinsics, config, make_segmenter(config), source=str(args.left))
    records = [d.measurement.to_json() | {"score": d.score} for d in detections]
    print(json_text(records[0] if config.multiple == "refuse" else records, indent=2))
    return 0


def cmd_vision_eval(args: argparse.Namespace) -> int:
    from v2f.io import atomic_write_text
    from v2f.vision.evaluate import evaluate_vision, summarise
    from v2f.vision.segmenters import default_segmenters

    config = _vision_config(args)
    frame = evaluate_vision(args.n, args.seed, config, default_segmenters(config), progress=not args.json)
    table = summarise(frame)
    if args.out:
        atomic_write_text(args.out, frame.to_csv(index=False))
    if args.json:
        print(json_text({"n": args.n, "seed": args.seed, "summary": table.to_dict(orient="records")}, indent=2))
    else:
        import pandas as pd

        with pd.option_context("display.width", 220, "display.max_columns", 20):
            print(table.round(3).to_string(index=False))
    return 0


def cmd_vision_train(args: argparse.Namespace) -> int:
    from v2f.io import staged_dir
    from v2f.vision.maskrcnn.training import TrainConfig, train

    config = TrainConfig(
        backbone=args.backbone,
        n_images=args.n_images,
        epochs=args.epochs,
        batch_size=args.batch_size,
        learning_rate=args.lr,
        patience=args.patience,
        image_scale=args.scale,
        seed=args.seed,
        init_weights=str(args.init_weights or ""),
    )
    with staged_dir(args.out) as stage:
        history = train(config, stage)
    best = min(history, key=lambda r: r["val_total"])
    print(
        f"wrote {args.out}: best.pt (epoch {best['epoch']}, validation loss {best['val_total']:.4f}), last.pt, "
        "history.csv"
    )
    return 0
