"""Shared command-line plumbing: ``key=value`` arguments and one-line errors (exit 2)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from jaxnav.config import ConfigError


def split_args(argv: Sequence[str], options: dict[str, str]) -> tuple[dict[str, str], list[str]]:
    """Split ``key=value`` arguments into the script's own options and config overrides.

    Args:
        argv: the arguments (without the program name).
        options: the script's own keys and their defaults (e.g. ``{"out": "a.gif"}``).

    Returns:
        (options with the given values, remaining ``section.key=value`` overrides).
    """
    opts, overrides = dict(options), []
    for arg in argv:
        if "=" not in arg:
            raise ConfigError(arg, "arguments look like key=value (e.g. config=configs/ppo.yaml)")
        key, value = arg.split("=", 1)
        if key in opts:
            opts[key] = value
        else:  # a config key (section.key or a top-level one such as algo): checked on load
            overrides.append(arg)
    return opts, overrides


def int_option(opts: dict[str, str], key: str) -> int:
    try:
        return int(opts[key])
    except ValueError:
        raise ConfigError(key, f"expected an integer, got {opts[key]!r}") from None


def run_main(main: Callable[[list[str]], int | None]) -> None:
    """Run ``main(argv)``; a ConfigError prints one line and exits with code 2."""
    try:
        code = main(sys.argv[1:])
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    sys.exit(code or 0)
