"""The sim-to-real handoff's verdict: the twin computed the targets, the cell executed them. They agree when

- the outcome is the same;
- the closing curves agree: at each count the cell read in contact within the twin's, its force lies within 15 % of
  the twin's there (interpolated between the twin's counts) plus four standard deviations of the difference of two
  load-cell readings. This is the twin's fidelity: the same fruit, pads and load cell answer the same squeeze;
- and, where only the set-point set the hold (no in-hand bound in either run), the cell held the fruit within 15 % of
  the twin's hold force, or within one POS count's force step where that is larger: the closing stops on a count, so
  two faithful runs of a fruit whose set-point falls near a count's boundary stop a count apart (measured on the
  emulated cell: 0.453 N against the twin's 0.376 N, one count of 0.09 N; in other runs of the same fruit 0.370 N).

An in-hand bound sets the hold from the run's own noisy touches, so two faithful runs differ by more than a count:
measured on the emulated cell for one Ajwa in 28 runs, the hold spread 0.446-0.623 N (counts 166-168) against the
twin's 0.609 N and the fitted stiffness 641-990 kPa (16 of them logged it), while the forces at each count agreed
within 4 %. The hold alone disagreed in 3 of the 28; there the curve, not the hold, is the verdict."""

from __future__ import annotations

import math

import numpy as np

from v2f.control.episode import EpisodeResult

HOLD_FORCE_TOLERANCE = 0.15  # relative to the twin's hold force, and to its force at each count of the curve
READING_SDS = 4.0  # the curve's allowance for load-cell noise, in standard deviations of a difference of two readings


def agrees(
    twin_outcome: str,
    twin_hold_force_n: float,
    cell_outcome: str,
    cell_hold_force_n: float,
    count_step_n: float = 0.0,
) -> bool:
    """`count_step_n`: the force one POS count added at the hold, the larger of the two runs'."""
    return cell_outcome == twin_outcome and abs(cell_hold_force_n - twin_hold_force_n) <= max(
        HOLD_FORCE_TOLERANCE * twin_hold_force_n, count_step_n
    )


def last_count_step_n(force_trace) -> float:
    """The force the last POS count added while closing ((t, POS, force) rows; 0 with fewer than two)."""
    return max(float(force_trace[-1][2]) - float(force_trace[-2][2]), 0.0) if len(force_trace) >= 2 else 0.0


def curve_deviations_n(twin_trace, cell_trace, contact_force_n: float, noise_sd_n: float) -> list[tuple[int, float]]:
    """(POS, force beyond the allowance) at each count the cell read in contact, within the twin's touching counts,
    where the two closing curves ((t, POS, force) rows) disagree; empty when they agree."""
    twin = sorted((int(p), float(f)) for _, p, f in twin_trace if f > contact_force_n)
    if len(twin) < 2:
        return []
    pos, force = np.array(twin, float).T
    allowance = READING_SDS * math.sqrt(2.0) * noise_sd_n
    deviations = []
    for _, p, f in cell_trace:
        if f > contact_force_n and pos[0] <= p <= pos[-1]:
            expected = float(np.interp(p, pos, force))
            excess = abs(float(f) - expected) - (HOLD_FORCE_TOLERANCE * expected + allowance)
            if excess > 0:
                deviations.append((int(p), round(excess, 4)))
    return deviations


def twin_report(twin: EpisodeResult) -> dict:
    """The twin episode's entry of handoff.json: its Table III row, outcome and reason."""
    return twin.table_row() | {"outcome": twin.log.outcome, "reason": twin.log.reason}


def cell_report(cell_log: dict, twin: EpisodeResult) -> dict:
    """The cell episode's entry of handoff.json from its JSON log, with the verdict against the twin's."""
    hold_twin, hold_cell = twin.log.hold_force_n, cell_log["hold_force_n"]
    cell_trace = cell_log.get("force_trace", [])
    in_hand = twin.log.refinement is not None or cell_log.get("refinement") is not None
    deviations = curve_deviations_n(
        twin.log.force_trace, cell_trace, twin.config.controller.contact_force_n, twin.world.load_cell_noise_n
    )
    same_outcome = cell_log["outcome"] == twin.log.outcome
    hold_agrees = agrees(
        twin.log.outcome,
        hold_twin,
        cell_log["outcome"],
        hold_cell,
        max(last_count_step_n(twin.log.force_trace), last_count_step_n(cell_trace)),
    )
    return {
        "outcome": cell_log["outcome"],
        "reason": cell_log["reason"],
        "hold_force_N": hold_cell,
        "F_set_N": (cell_log["setpoint"] or {}).get("F_set_N"),
        "twin_hold_force_N": hold_twin,
        "hold_set_by": "in-hand bound" if in_hand else "set-point",
        "curve_deviations": [{"POS": p, "beyond_allowance_N": e} for p, e in deviations],
        "agrees_with_twin": same_outcome and not deviations and (in_hand or hold_agrees),
    }
