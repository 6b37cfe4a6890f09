"""Exceptions of the package: every bad input ends in one of these, with a message naming it."""


class WindrowError(Exception):
    """Base class of all errors raised by windrow_centerline on bad input or configuration."""


class CloudFormatError(WindrowError):
    """A point cloud whose layout or data cannot be decoded."""


class UrdfError(WindrowError):
    """A URDF that cannot be parsed, or a frame or path that it does not define."""


class SettingsError(WindrowError):
    """A parameter value, or combination of values, that the detector cannot run with."""


class CalibrationError(WindrowError):
    """Clouds from which no mount correction can be estimated, or a rig it cannot be written to."""


class StartupError(WindrowError):
    """Configuration that keeps the node from starting; the message says what to fix."""
