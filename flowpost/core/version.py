"""The version of flowpost (one place; the package, the writer and the CLI read it here)."""

__version__ = "0.1.0"
