"""Exception types shared by the core; every message says what was wrong, where, and what to do."""


class ScoutError(Exception):
    """Base class of every error scout raises on purpose."""


class InvalidInputError(ScoutError, ValueError):
    """An input (file, mesh, image, argument) cannot be used as given."""


class UnsafeNameError(InvalidInputError):
    """A name that would become a path component is not safe to use as one."""


class MissingResourceError(ScoutError, FileNotFoundError):
    """A local file the caller must provide (weights, dataset, package data) is absent."""


class ArtifactError(ScoutError):
    """A stored artifact is missing, foreign or was tampered with."""


class StorageError(ScoutError, OSError):
    """A file or folder cannot be written (disk full, read-only folder); the message names the path."""
