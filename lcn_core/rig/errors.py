"""The rig's errors, one owner for all its parts (drivers, laser, rig, closed loop).

The API maps them: :class:`RigRefused` (and :class:`RigCancelled`) to 409, any other
:class:`RigError` to 503.
"""

from __future__ import annotations


class RigError(RuntimeError):
    """A hardware problem: the message says which device and what happened."""


class RigTimeout(RigError):
    """A device or a command did not answer in time."""


class Disconnected(RigError):
    """A device's line is gone (a serial port unplugged, a socket closed)."""


class RigRefused(RigError):
    """A command the rig's present state does not allow (fire while disarmed, anything after e-stop)."""


class RigCancelled(RigRefused):
    """A queued or running command that a stop, e-stop or disarm cancelled (its caller gets a 409)."""
