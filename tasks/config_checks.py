"""Config errors and range checks, shared by every config dataclass of the project.

Lives on the ManiSkill side (no dependency beyond the standard library) so that the task's own
configuration, which users fill through ``gym.make`` keyword arguments, is checked the same way as the
training and evaluation configs in ``aer.config``.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value is unknown, mistyped or out of range; the message names the key."""


class OutOfRange(ConfigError):
    """Raised by :func:`check`; ``aer.config.from_dict`` adds the source and the full dotted key."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"key '{key}' {reason}")
        self.key, self.reason = key, reason


def check(condition: bool, key: str, reason: str) -> None:
    """Range check for a dataclass ``__post_init__``: raise :class:`OutOfRange` unless ``condition``.

    ``reason`` reads after the key: ``check(n > 0, "num_objects", "must be at least 1, got 0")``.
    """
    if not condition:
        raise OutOfRange(key, reason)
