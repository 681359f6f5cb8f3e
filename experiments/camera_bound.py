"""How well the set-point's lower bound holds when eps_y is the group's prior (what a camera-driven controller has),
and what each lower-bound percentile would grip, refuse and damage, on lab fruits no fit saw.

Run: python experiments/camera_bound.py [--train-seed 0] [--n-train 500] [--seeds 12345 777] [--n 2000]
         [--frontier-seed 90210] [--n-frontier 900] [--percentiles 5 10 20 30]

It trains V2F (proposed) on the lab's dataset, predicts fresh fruits with their group's eps_y prior, and prints
(1) per seed: how often the truth lies above the lower bound calibrated on measured eps_y and above the one calibrated
for the prior, the two-sided 90 % coverage and the median bound / truth; (2) per percentile: the fraction of fruits the
envelope accepts (0.9 x the bound's F_y clears 1.5 x F_slip, friction drawn from the campaigns' range 0.4-0.6),
the fraction placed intact (accepted, true F_y above that floor) and damaged (accepted, true F_y below it), against
the fraction an oracle with the true F_y accepts. A quick estimate of a campaign's trade-off, not a twin rollout:
docs/controller.md compares both.
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd

from v2f.lab.dataset import make_dataset
from v2f.model.eps_prior import with_prior_eps_y
from v2f.model.proposed import V2FProposed
from v2f.model.setpoint import GraspEnvelopeConfig, stress_force_n
from v2f.physics.slip import coulomb_min_grip_force_n

FRICTION_RANGE = (0.4, 0.6)  # CampaignConfig.friction_range


def coverage(model: V2FProposed, frame: pd.DataFrame) -> dict[str, float]:
    truth = frame["stress_y_kPa"].to_numpy()
    camera = with_prior_eps_y(frame, model.eps_y_prior_)
    measured = model.predict_details(camera)
    prior = model.predict_details(camera, eps_y_from_prior=True)
    return {
        "above_bound_measured_calibration": float(np.mean(truth >= measured["sigma_lower_bound_kPa"])),
        "above_bound_prior_calibration": float(np.mean(truth >= prior["sigma_lower_bound_kPa"])),
        "two_sided_90_prior_calibration": float(
            np.mean((truth >= prior["sigma_lower_kPa"]) & (truth <= prior["sigma_upper_kPa"]))
        ),
        "median_bound_over_truth_prior": float(np.median(prior["sigma_lower_bound_kPa"] / truth)),
    }


def frontier(model: V2FProposed, frame: pd.DataFrame, percentiles: list[float], seed: int) -> pd.DataFrame:
    envelope = GraspEnvelopeConfig()
    rng = np.random.default_rng(seed)
    mu = rng.uniform(*FRICTION_RANGE, len(frame))
    mass_kg = envelope.density_g_cm3 * frame["V0_cm3"].to_numpy() / 1000.0
    floor = envelope.slip_floor_n(coulomb_min_grip_force_n(mass_kg, mu, envelope.max_acceleration_m_s2))
    f_y = frame["truth_F_y_N"].to_numpy()
    camera = with_prior_eps_y(frame, model.eps_y_prior_)
    rows = [{"percentile": "oracle", "accepted": float(np.mean(envelope.safety_factor * f_y >= floor))}]
    for p in percentiles:
        bound = model.predict_details(camera, eps_y_from_prior=True, lower_percentile=p)["sigma_lower_bound_kPa"]
        accepted = envelope.safety_factor * stress_force_n(bound.to_numpy(), frame["A0_cm2"].to_numpy()) >= floor
        rows.append(
            {
                "percentile": f"{p:g}",
                "accepted": float(accepted.mean()),
                "placed_intact": float(np.mean(accepted & (f_y >= floor))),
                "damaged": float(np.mean(accepted & (f_y < floor))),
            }
        )
    return pd.DataFrame(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train-seed", type=int, default=0)
    parser.add_argument("--n-train", type=int, default=500)
    parser.add_argument("--seeds", type=int, nargs="+", default=[12345, 777])
    parser.add_argument("--n", type=int, default=2000)
    parser.add_argument("--frontier-seed", type=int, default=90210)
    parser.add_argument("--n-frontier", type=int, default=900)
    parser.add_argument("--percentiles", type=float, nargs="+", default=[5.0, 10.0, 20.0, 30.0])
    args = parser.parse_args()
    model = V2FProposed(seed=args.train_seed).fit(make_dataset(args.n_train, args.train_seed))
    for seed in args.seeds:
        print(f"fresh fruits, seed {seed} (n {args.n}):")
        for name, value in coverage(model, make_dataset(args.n, seed)).items():
            print(f"  {name:36s} {value:.3f}")
    table = frontier(model, make_dataset(args.n_frontier, args.frontier_seed), args.percentiles, seed=1)
    print(f"\ntrade-off per percentile, seed {args.frontier_seed} (n {args.n_frontier}):")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3f}"))


if __name__ == "__main__":
    main()
