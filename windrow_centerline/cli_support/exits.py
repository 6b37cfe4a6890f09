"""How a command refuses: one line on stderr naming the command and what is wrong, exit code 2."""

from __future__ import annotations

import sys

USAGE_ERROR = 2  # argparse's own code for a command line it refuses


def refuse(prog: str, reason: object) -> int:
    """Print ``prog: reason`` on stderr and give the exit code of a refused command."""
    print(f'{prog}: {reason}', file=sys.stderr)
    return USAGE_ERROR
