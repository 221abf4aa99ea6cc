"""What every command of the command line shares: its one output function, its user error,
its exit code for bad input, and the machine description every benchmark prints.

Shell: the only module of the package that prints.
"""

from __future__ import annotations

import os
import platform
import sys

EXIT_BAD_INPUT = 2


class CliError(Exception):
    """A user error the CLI reports with exit code 2."""


def emit(*parts: object, err: bool = False, end: str = "\n", flush: bool = False) -> None:
    """What the command prints: to stdout, or stderr with ``err`` (messages, progress notes).
    The one place the command line writes output; everything else logs."""
    print(*parts, file=sys.stderr if err else sys.stdout, end=end, flush=flush)


def machine_description() -> str:
    """CPU model, core count and Python version of this machine."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"
