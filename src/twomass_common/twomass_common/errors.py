"""User-facing errors: each one is printed as a single line and ends the CLI with exit code 2."""

from __future__ import annotations

__all__ = ["BagError", "ConfigError", "ModelFileError", "ScenarioError", "TwomassError"]


class TwomassError(Exception):
    """Bad input from the user: a parameter, scenario, model file or bag."""


class ConfigError(TwomassError):
    """A parameter name, value or parameter file is wrong."""


class ScenarioError(TwomassError):
    """A scenario name or scenario file is wrong."""


class BagError(TwomassError):
    """A bag is missing, unreadable, truncated or lacks a topic."""


class ModelFileError(TwomassError):
    """A model file is missing, malformed or does not fit where it is used."""
