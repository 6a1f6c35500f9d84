"""moldfiber: open multi-scale prediction of fiber orientation in injection molding."""

__version__ = "0.1.0"
