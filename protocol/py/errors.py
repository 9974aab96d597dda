"""Exceptions of protocol v1 decoding and encoding; each names what was wrong."""

from __future__ import annotations


class ProtocolError(ValueError):
    """Base of every protocol v1 error."""


class FrameLengthError(ProtocolError):
    """The frame's data length differs from the message's DBC length."""


class FrameTooShort(FrameLengthError):
    pass


class FrameTooLong(FrameLengthError):
    pass


class UnknownFrameId(ProtocolError):
    """The identifier is not a protocol v1 message."""


class CrcError(ProtocolError):
    """The E2E CRC of a reference frame does not match."""


class ValueOutOfRange(ProtocolError):
    """A raw field lies outside the DBC's limits (e.g. the reserved invalid raw minimum)."""


class SequenceError(ProtocolError):
    """An E2E alive counter was repeated or jumped too far."""
