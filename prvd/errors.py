"""The exception family of prvd: every error a user can cause is a :class:`PrvdError`."""

from __future__ import annotations

from collections.abc import Iterable


class PrvdError(Exception):
    """Root of every error prvd raises on bad input or an impossible request."""


class UnknownNameError(PrvdError, KeyError):
    """A name (task, camera, marker, robot, ...) that does not exist.

    The message lists the names that do exist, like mink's ``InvalidFrame``.
    """

    def __init__(self, kind: str, name: str, valid: Iterable[str]):
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(f"unknown {kind} {name!r}; valid: {', '.join(self.valid)}")

    def __str__(self) -> str:  # KeyError would quote the message.
        return self.args[0]


class OutputExistsError(PrvdError):
    """An output folder already holds data and overwriting was not asked for."""


class CalibrationError(PrvdError):
    """A camera or rig description (``rig.json``) is malformed or inconsistent."""


class DatasetError(PrvdError):
    """A demo dir or a demo set does not follow the ``prvd-demo/1`` format."""


class SceneError(PrvdError):
    """A scene cannot be composed or compiled from the given parameters."""


class GeometryError(PrvdError, ValueError):
    """A rotation, quaternion or curve that is not one (a non-orthonormal matrix, say)."""


class ContractError(PrvdError, ValueError):
    """A document that breaks its file's contract (``prvd/schemas/``): a field outside its
    schema, or NaN or Infinity, which JSON cannot hold."""
