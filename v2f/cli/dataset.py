"""`v2f dataset`: generate, check and inspect compression datasets."""

from __future__ import annotations

import argparse
from pathlib import Path

from v2f.cli.options import add_out, add_quiet, add_seed, add_table_options, number, table_config
from v2f.errors import InputError
from v2f.io import json_text


def add_dataset(sub) -> None:
    dataset = sub.add_parser("dataset", help="generate, check and inspect compression datasets")
    dsub = dataset.add_subparsers(dest="dataset_command", required=True)
    make = dsub.add_parser("make", help="run the virtual compression lab")
    make.add_argument("--n", type=number(int, 1, 10**7), default=500, help="number of samples (default 500)")
    add_seed(make)
    add_out(make, "CSV to write (a .meta.json goes beside it)", kind="file")
    add_quiet(make, "no progress bar")
    _add_lab_options(make)
    make.set_defaults(func=cmd_dataset_make)

    validate = dsub.add_parser("validate", help="check a dataset CSV against the schema")
    validate.add_argument("file", type=Path)
    validate.set_defaults(func=cmd_dataset_validate)

    desc = dsub.add_parser("describe", help="counts and means per (date_type, hydration_state)")
    desc.add_argument("file", type=Path)
    desc.add_argument("--json", action="store_true")
    desc.set_defaults(func=cmd_dataset_describe)

    plot = dsub.add_parser("plot-curve", help="force-deformation figure with LL, y and R marked")
    source = plot.add_mutually_exclusive_group()
    source.add_argument("--curve", type=Path, help="CSV with time_s, force_N, deformation_mm (a real test)")
    source.add_argument(
        "--sample", type=number(int, 0, 10**7), default=0, help="index of a lab sample to regenerate (default 0)"
    )
    add_seed(plot, "the dataset's seed, with --sample")
    add_out(plot, "PNG to write", kind="file")
    add_out(plot, "also write the curve as CSV", required=False, kind="file", option="--save-csv")
    _add_lab_options(plot)
    plot.set_defaults(func=cmd_dataset_plot_curve)


def _add_lab_options(p: argparse.ArgumentParser) -> None:
    add_table_options(p, "lab", "the compression test")


def _lab_config(args: argparse.Namespace):
    from v2f.lab.compression import CompressionTestConfig

    return table_config(CompressionTestConfig, args, "lab")


def cmd_dataset_make(args: argparse.Namespace) -> int:
    from v2f.io import atomic_write_json, atomic_write_text, staged_dir
    from v2f.lab.dataset import dataset_metadata, make_dataset, to_csv_text

    config = _lab_config(args)
    frame = make_dataset(args.n, args.seed, config, progress=not args.quiet)
    metadata = dataset_metadata(args.n, args.seed, config)
    with staged_dir(args.out.parent) as stage:  # the CSV and its .meta.json arrive together or not at all
        atomic_write_text(stage / args.out.name, to_csv_text(frame))
        atomic_write_json(stage / (args.out.name + ".meta.json"), metadata)
    print(f"wrote {len(frame)} samples to {args.out} (seed {args.seed})")
    return 0


def cmd_dataset_validate(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import load_dataset

    frame = load_dataset(args.file)
    groups = frame.groupby(["date_type", "hydration_state"]).ngroups
    print(f"{args.file}: valid, {len(frame)} samples in {groups} (date_type, hydration_state) groups")
    return 0


def cmd_dataset_describe(args: argparse.Namespace) -> int:
    from v2f.lab.dataset import describe, load_dataset

    table = describe(load_dataset(args.file))
    if args.json:
        records = table.reset_index().to_dict(orient="records")
        print(json_text(records, indent=2))
    else:
        import pandas as pd

        with pd.option_context("display.width", 200, "display.max_columns", 40):
            print(table.round(3).to_string())
    return 0


def cmd_dataset_plot_curve(args: argparse.Namespace) -> int:
    from v2f.io import atomic_write
    from v2f.lab.detect import detect_points, read_curve_csv, write_curve_csv
    from v2f.plots import plot_force_deformation

    if args.curve is not None:
        curve, title = read_curve_csv(args.curve), f"{args.curve.name}"
        points = detect_points(curve, source=str(args.curve))
    else:
        from v2f.lab.dataset import simulate_samples

        if args.sample < 0:
            raise InputError(f"--sample: must be a sample index >= 0, got {args.sample}")
        fruits, curves, rows = simulate_samples(args.seed, [args.sample], _lab_config(args))
        curve, fruit = curves[0], fruits[0]
        points = detect_points(curve, source=f"sample {args.sample}")
        title = f"{rows[0]['sample_id']} (seed {args.seed}): {fruit.cultivar}, {fruit.hydration}"
    if args.save_csv is None:
        plot_force_deformation(curve, points, args.out, title)
    else:  # the figure inside the CSV's write: a CSV that cannot be written leaves no figure either
        atomic_write(
            args.save_csv,
            lambda tmp: (write_curve_csv(curve, tmp), plot_force_deformation(curve, points, args.out, title)),
        )
    rupture = points.rupture
    summary = {
        "linear_limit": {"D_mm": points.linear_limit.deformation_m * 1e3, "F_N": points.linear_limit.force_n},
        "bioyield": {"D_mm": points.bioyield.deformation_m * 1e3, "F_N": points.bioyield.force_n},
        "rupture": None if rupture is None else {"D_mm": rupture.deformation_m * 1e3, "F_N": rupture.force_n},
        "figure": str(args.out),
    }
    print(json_text(summary, indent=2))
    return 0
