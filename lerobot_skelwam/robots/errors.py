"""Errors of the robot drivers. Each names what happened and what to do."""

from ..exceptions import SkelWAMError


class RobotConnectionError(SkelWAMError, ConnectionError):
    """The link to the controller failed or was lost; motion has stopped."""


class RobotFault(SkelWAMError, RuntimeError):
    """The controller reports an error, protective or emergency stop; motion has stopped."""


class ProtocolError(SkelWAMError, RuntimeError):
    """A reply that was missing, late or not what the protocol defines."""


class CommandRefused(SkelWAMError, RuntimeError):
    """The controller refused a command (its errorCode and errorMsg are in the message)."""


class OperatorTimeout(SkelWAMError, TimeoutError):
    """An operator's action the driver waits for (e.g. holding free drive) did not happen in time."""
