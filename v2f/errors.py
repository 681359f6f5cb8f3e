"""Errors a user can fix: the CLI prints them as one line and exits with status 2."""


class InputError(Exception):
    """Bad input: a file, a column, a value or an option; the message names it and says what is wrong."""


class DeviceUnreachable(Exception):
    """A device of the cell cannot be connected (a wrong address, a cable, a device switched off): the CLI prints
    `v2f: device fault: ...` and exits with status 3, before any episode began, so nothing is written."""


class Refusal(Exception):
    """A request the safety envelope will not carry out (settings that break its guarantee): the CLI prints
    `v2f: refused: ...` and exits with status 3, as `predict` does for a fruit it refuses."""
