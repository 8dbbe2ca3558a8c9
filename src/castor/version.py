"""castor-shimmy's version, one source: the package metadata (pyproject.toml). A leaf module, so that
every layer (the builder writes it into the FMUs, the command line prints it) reads it from here."""

from importlib import metadata as _metadata

__all__ = ["__version__"]

try:
    __version__ = _metadata.version("castor-shimmy")
except _metadata.PackageNotFoundError:      # a source tree that is not installed
    __version__ = "0+unknown"
