"""The sim-to-real handoff's verdict: the twin computed the targets, the cell executed them; they agree when the
outcome is the same and the cell held the fruit within 15 % of the twin's hold force, or within one POS count's
force step where that is larger: the closing stops on a count, so two faithful runs of a fruit whose set-point
falls near a count's boundary stop a count apart (measured on the emulated cell: 0.453 N against the twin's
0.376 N, one count of 0.09 N; in other runs of the same fruit 0.370 N)."""

from __future__ import annotations

from v2f.control.episode import EpisodeResult

HOLD_FORCE_TOLERANCE = 0.15  # relative to the twin's hold force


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


def twin_report(twin: EpisodeResult) -> dict:
    """The twin episode's entry of handoff.json: its Table III row, outcome and reason."""
    return twin.table_row() | {"outcome": twin.log.outcome, "reason": twin.log.reason}


def cell_report(cell_log: dict, twin: EpisodeResult) -> dict:
    """The cell episode's entry of handoff.json from its JSON log, with the verdict against the twin's."""
    hold_twin, hold_cell = twin.log.hold_force_n, cell_log["hold_force_n"]
    return {
        "outcome": cell_log["outcome"],
        "reason": cell_log["reason"],
        "hold_force_N": hold_cell,
        "F_set_N": (cell_log["setpoint"] or {}).get("F_set_N"),
        "twin_hold_force_N": hold_twin,
        "agrees_with_twin": agrees(
            twin.log.outcome,
            hold_twin,
            cell_log["outcome"],
            hold_cell,
            max(last_count_step_n(twin.log.force_trace), last_count_step_n(cell_log.get("force_trace", []))),
        ),
    }
