"""The training domain of a fitted model: which groups it saw and how far its numeric inputs ranged.

A fruit outside it (a group the model never saw, or a size or strain far beyond the training data) gets a refusal
reason instead of a set-point; every caller of `compute_setpoint` (predict, the controller, the environment) gets it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import pandas as pd

from v2f.model.features import groups_of

CHECKED = ("Y0_cm", "Z0_cm", "A0_cm2", "V0_cm3", "eps_y")
RANGE_FACTOR = 1.5  # how far beyond the training extremes a value may lie, as a ratio


@dataclass(frozen=True)
class TrainingDomain:
    groups: tuple[str, ...]
    minimum: dict[str, float]
    maximum: dict[str, float]

    @classmethod
    def of(cls, frame: pd.DataFrame) -> TrainingDomain:
        values = {c: pd.to_numeric(frame[c]).to_numpy(float) for c in CHECKED}
        return cls(
            tuple(sorted(set(groups_of(frame)))),
            {c: float(v.min()) for c, v in values.items()},
            {c: float(v.max()) for c, v in values.items()},
        )

    @classmethod
    def from_json(cls, data: dict) -> TrainingDomain:
        return cls(tuple(data["groups"]), dict(data["minimum"]), dict(data["maximum"]))

    def to_json(self) -> dict:
        return asdict(self)

    def reason(self, row: dict) -> str | None:
        """Why the model must not be trusted on this fruit, or None when it lies inside the training domain."""
        group = f"{row['date_type']}/{row['hydration_state']}"
        if group not in self.groups:
            return f"out of the training domain: group {group} was never seen in training ({', '.join(self.groups)})"
        for c in CHECKED:
            value = float(row[c])
            low, high = self.minimum[c] / RANGE_FACTOR, self.maximum[c] * RANGE_FACTOR
            if not low <= value <= high:
                return (
                    f"out of the training domain: {c} {value:g} lies outside {low:.3g}..{high:.3g} "
                    f"(training range {self.minimum[c]:.3g}..{self.maximum[c]:.3g}, widened {RANGE_FACTOR}x)"
                )
        return None
