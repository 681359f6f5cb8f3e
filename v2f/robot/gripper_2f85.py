"""The Robotiq 2F-85's register maths: POS <-> opening width, SPE -> speed, FOR -> force limit, the OBJ status
codes, and where its pinch point sits on the UR10e's flange."""

from __future__ import annotations

import numpy as np

STROKE_M = 0.085
POS_OPEN = 3.0  # POS count at full opening
POS_CLOSED = 230.0  # POS count at zero width
STROKE_PER_COUNT_M = STROKE_M / (POS_CLOSED - POS_OPEN)  # ~0.37 mm per count
SPEED_RANGE_M_S = (0.020, 0.150)  # opening-width rate at SPE 0 and 255
FORCE_RANGE_N = (20.0, 235.0)  # grip force limit at FOR 0 and 255
TCP_OFFSET_M = 0.156  # flange to the pinch point between the pads (the real 2F-85 on its coupling)
TOOL_OFFSET_M = (0.0, 0.0, TCP_OFFSET_M)  # the same, as a vector in the flange frame
# OBJ, the object-detection status.
OBJ_MOVING = 0  # moving to the requested position
OBJ_CONTACT_OPENING = 1  # stopped by an object while opening
OBJ_CONTACT_CLOSING = 2  # stopped by an object while closing
OBJ_AT_TARGET = 3  # arrived at the requested position: no object
STA_RESET, STA_ACTIVE = 0, 3  # gSTA: activation status
FLT_ACTION_DELAYED = 5  # gFLT: a command before activation completed


def width_of_pos(pos: float) -> float:
    """Opening between the pads (m) for a POS count."""
    return float(STROKE_M - np.clip(pos - POS_OPEN, 0.0, POS_CLOSED - POS_OPEN) * STROKE_PER_COUNT_M)


def pos_of_width(width_m: float) -> float:
    """POS count (fractional) that opens the pads to `width_m`."""
    return float(POS_OPEN + (STROKE_M - np.clip(width_m, 0.0, STROKE_M)) / STROKE_PER_COUNT_M)


def speed_of_spe(spe: int) -> float:
    """Opening-width rate (m/s) for SPE 0-255."""
    lo, hi = SPEED_RANGE_M_S
    return lo + (hi - lo) * float(np.clip(spe, 0, 255)) / 255.0


def force_of_for(force_register: int) -> float:
    """Grip force limit (N) for FOR 0-255: the motor-current limit, not a closed-loop force."""
    lo, hi = FORCE_RANGE_N
    return lo + (hi - lo) * float(np.clip(force_register, 0, 255)) / 255.0
