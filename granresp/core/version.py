"""The package version, in the layer every other layer may import."""

__version__ = "0.1.0"
