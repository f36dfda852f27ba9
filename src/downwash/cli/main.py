"""The ``downwash`` command line.

Every user error (bad file, bad setting) ends with one line on stderr and exit
status 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import importlib
import logging
import os
import sys
import warnings
from collections.abc import Sequence

import numpy as np

from downwash._version import __version__
from downwash.cli.common import EXIT_STATUS_HELP, with_flags
from downwash.errors import DownwashError
from downwash.records import DownwashWarning

__all__ = ["ADD_PARSERS", "CommandModule", "build_parser", "main", "run"]


class _Parser(argparse.ArgumentParser):
    """Argument parser whose errors are one line and exit status 2."""

    def error(self, message: str):  # noqa: D102
        self.exit(2, f"{self.prog}: error: {message}\n")


class CommandModule:
    """The ``add_<name>_parser`` of a command module, imported only when it is called.

    A command's run imports only its own module (and what that imports):
    :func:`main` builds the parser of the command named on the command line
    alone, so ``downwash fit`` never loads the diagnosis loop, the sampler or
    the plots. ``downwash --help`` (and :func:`build_parser` without a command)
    builds them all.

    Parameters
    ----------
    module : str
        The command module (``downwash.cli.fit``).
    commands : tuple of str
        The sub-commands its ``add_<name>_parser`` adds.
    """

    def __init__(self, module: str, commands: tuple[str, ...]) -> None:
        self.module = module
        self.__module__ = module  # where the adder lives, as for a plain function
        self.__name__ = f"add_{module.rpartition('.')[2]}_parser"
        self.commands = tuple(commands)

    def __call__(self, subparsers) -> None:
        """Import the module and add its sub-command(s) to ``subparsers``."""
        getattr(importlib.import_module(self.module), self.__name__)(subparsers)

    def __repr__(self) -> str:
        return f"CommandModule({self.module!r}, {self.commands!r})"


ADD_PARSERS = (
    CommandModule("downwash.cli.demo", ("demo",)),
    CommandModule("downwash.cli.simulate", ("simulate",)),
    CommandModule("downwash.cli.fit", ("fit",)),
    CommandModule("downwash.cli.effects", ("effects",)),
    CommandModule("downwash.cli.prior", ("prior",)),
    CommandModule("downwash.cli.reproduce", ("reproduce",)),
    CommandModule("downwash.cli.sample", ("sample", "summary", "corner", "compare", "bode")),
    CommandModule("downwash.cli.sensitivity", ("sensitivity",)),
    CommandModule("downwash.cli.diagnose", ("diagnose",)),
    CommandModule("downwash.cli.design", ("design",)),
    CommandModule("downwash.cli.check", ("check",)),
    CommandModule("downwash.cli.campaign", ("campaign",)),
)
"""One adder per command module, each adding its sub-command(s), in the help's order.

A new command lives in its own module of :mod:`downwash.cli` with an
``add_<name>_parser(subparsers)`` that calls ``subparsers.add_parser`` and
sets ``func`` to the function that runs it; it joins the command line here, as
a :class:`CommandModule` naming the sub-commands it adds (so that only the
command being run is imported) or as the function itself (imported always)."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of the ``downwash`` command.

    Parameters
    ----------
    command : str, optional
        Build only this sub-command's parser (and import only its module); by
        default, or for a name no module adds, every sub-command's.
    """
    p = _Parser(prog="downwash", description="Bayesian frequency-domain identification of "
                "aircraft short-period dynamics, with unsteady downwash.",
                epilog="start with 'downwash demo'; 'downwash COMMAND --help' for a command. "
                + EXIT_STATUS_HELP)
    p.add_argument("--version", action="version", version=f"downwash {__version__}",
                   help="print the version and exit")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    p.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = p.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    known = {c for add in ADD_PARSERS for c in getattr(add, "commands", ())}
    for add_parser in ADD_PARSERS:
        if command not in known or command in getattr(add_parser, "commands", (command,)):
            add_parser(sub)
    return p


def _command_of(argv: Sequence[str]) -> str | None:
    """The sub-command named in ``argv``: its first word that is not a global option."""
    return next((a for a in argv if not a.startswith("-")), None)


def _one_line_warning(command: str):
    """A ``warnings.showwarning`` that prints one line: ``downwash CMD: warning: ...``."""
    def show(message, category, filename, lineno, file=None, line=None):
        kind = "" if issubclass(category, DownwashWarning) else f" ({category.__name__})"
        text = " ".join(str(message).split())
        print(f"downwash {command}: warning: {text}{kind}", file=sys.stderr)

    return show


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``downwash`` console script."""
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_of(argv))
    args = parser.parse_args(argv)
    if args.command is None:  # bare ``downwash``: the help, not an error
        parser.print_help()
        return 0
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        with contextlib.ExitStack() as stack:
            stack.enter_context(warnings.catch_warnings())
            if not args.debug:
                warnings.showwarning = _one_line_warning(args.command)
            if not (args.debug or args.verbose):
                # floating-point faults are checked where they matter (non-finite records
                # are refused, the sampler counts -inf); numpy's warnings would only add
                # lines to the one-line contract
                stack.enter_context(np.errstate(all="ignore"))
            return int(args.func(args) or 0)
    except DownwashError as exc:
        if args.debug:
            raise
        print(f"downwash {args.command}: error: {with_flags(str(exc))}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader went away (``downwash summary run.nc | head``): stop quietly,
        # as other command-line tools do, and keep Python from complaining at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except OSError as exc:
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"downwash {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        hint = getattr(args, "resume_hint", None)
        text = hint(args, argv) if hint is not None else None
        print(f"downwash {args.command}: interrupted" + (f"; {text}" if text else ""),
              file=sys.stderr)
        return 130


def run() -> None:
    """The ``downwash`` console script and ``python -m downwash.cli``: :func:`main`, then exit.

    The objects alive when the command starts (the modules imported so far)
    and when it ends are frozen out of the garbage collector
    (:func:`gc.freeze`): the collections during the run skip the first, and
    the interpreter's exit does not walk every object the command made (every
    file is written and closed, every stream flushed by then). Measured on a
    ten-prior sensitivity study (4.4 s): 0.4 s of exit, 0.1 s of collections.
    :func:`main` itself, which tests and scripts call in-process, collects as
    usual.
    """
    gc.freeze()
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    run()
