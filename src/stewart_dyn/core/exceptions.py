"""Exceptions raised by stewart-dyn.

Every error names the offending input (file, field, value) and, where it applies, the
allowed range, so that a user can fix the input without reading the source.
"""


class StewartDynError(Exception):
    """Base class of every exception raised by stewart-dyn."""


class ModelError(StewartDynError, ValueError):
    """A robot description (URDF, MJCF) is missing, malformed or inconsistent."""


class ConfigurationError(StewartDynError, ValueError):
    """A configuration (TOML scenario, gains, parameters) has a bad field or value."""


class KinematicsError(StewartDynError, ValueError):
    """Base class of the kinematic failures."""


class WorkspaceError(KinematicsError):
    """A pose or leg length lies outside the workspace (stroke limits)."""


class SingularityError(KinematicsError):
    """The platform Jacobian is (near) singular at the requested configuration."""


class ForwardKinematicsError(KinematicsError):
    """Newton iterations of the forward kinematics did not converge."""


class SimulationError(StewartDynError, RuntimeError):
    """A closed-loop simulation could not be set up or run."""


class InputError(StewartDynError, ValueError):
    """An array argument has the wrong shape or non-finite entries."""


class IdentificationError(StewartDynError, ValueError):
    """Identification data are unusable: wrong length, non-finite samples, no excitation."""


class StewartDynWarning(UserWarning):
    """Base class of every warning issued by stewart-dyn."""


class CacheWarning(StewartDynWarning):
    """A cached compiled library was missing, corrupted or did not match its stored
    sha256; it was rebuilt (never loaded)."""
