"""The package's version, in a module that imports nothing (so any layer may read it)."""
__version__ = "0.7.0"
