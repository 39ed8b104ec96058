"""The package version (one place; ``pyproject.toml`` carries the same string for the installer)."""

__version__ = "0.1.0"
