"""The installed version of moldfiber (from the package metadata)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("moldfiber")
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0.0.0+unknown"
