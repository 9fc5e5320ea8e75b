"""The package version, in a room of its own so that the CLI need not import the package."""

__version__ = "0.1.0"
