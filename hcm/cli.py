"""What every command line tool of the project shares: bad input is one line on stderr and exit status 2."""

from __future__ import annotations

import argparse
import sys
from typing import NoReturn


class ArgumentParser(argparse.ArgumentParser):
    """:class:`argparse.ArgumentParser` whose errors (an unknown flag, a value that is not a number, a
    choice not offered, a missing argument) are one line, ``PROG: error: MESSAGE (see PROG --help)``,
    with exit status 2: argparse prints its usage first, which is a second line (or more). Subcommands
    made by :meth:`add_subparsers` are of this class too, and say their own ``prog`` (``hcm-motion sample``)."""

    def error(self, message: str) -> NoReturn:
        line = " ".join(message.split())  # argparse may wrap a long choice list
        print(f"{self.prog}: error: {line} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)
