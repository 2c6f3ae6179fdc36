"""The error of a configuration that cannot run (exit code 2 at the command line)."""


class ConfigError(ValueError):
    """A configuration that cannot run: unknown key, task or method, or a value out of range."""
