"""Exceptions that navscope raises for bad input; the CLI turns them into a one-line message and exit code 2."""

from __future__ import annotations


class NavscopeError(Exception):
    """Base class of navscope's own errors."""


class InputError(NavscopeError, ValueError):
    """Bad input: the message names the file, the line or message, and what is wrong."""


class ConfigError(InputError):
    """A bad configuration value or file (world, campaign, test spec, parameters)."""
