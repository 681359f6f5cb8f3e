"""The one exception family of the hardware drivers: a device that cannot be trusted right now."""


class DeviceFault(RuntimeError):
    """A device is missing, silent, stale, stopped or reporting a fault; the message names it and says why."""
