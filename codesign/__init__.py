"""codesign: nested plant/controller co-design over FMUs."""

__version__ = "0.1.0"
__all__ = ["__version__"]
