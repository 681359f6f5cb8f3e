"""The device errors every layer above the robot model shares."""


class Abort(Exception):
    """A safe stop: the gripper is opened and the arm stopped before this propagates."""


class DeviceFault(RuntimeError):
    """A device is missing, silent, stale, stopped or reporting a fault; the message names it and says why."""
