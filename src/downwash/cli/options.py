"""The option vocabulary every ``downwash`` command shares: names, defaults, help texts.

One spelling and one meaning per option across the commands: ``-o/--out``
for what a command writes, ``--overwrite`` to replace it, ``--force`` to
proceed despite failed data or plausibility checks (a hidden alias of
``--overwrite`` on commands that run no check), ``--model`` and
``--aircraft`` with the same defaults, ``--outputs`` as a comma-separated
list, units in the name where an option is not SI (``--amplitude-deg``).
:mod:`downwash.cli.common` re-exports these for the command modules.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence

from downwash.aircraft import builtin_names
from downwash.errors import SettingsError
from downwash.likelihood import NOISE_MODELS
from downwash.models import OUTPUTS
from downwash.models.base import ALL_OUTPUTS, MODEL_NAMES
from downwash.models.effects import EFFECTS

__all__ = [
    "DEFAULT_AIRCRAFT",
    "DEFAULT_MODEL",
    "DYNAMIC_PRESSURE_CHOICES",
    "EXIT_NOT_CONVERGED",
    "EXIT_STATUS_HELP",
    "FORCE_CHECKS_HELP",
    "NOISE_MODEL_CHOICES",
    "OUTPUTS_TEXT",
    "RECORD_HELP",
    "add_aircraft_option",
    "add_renamed_option",
    "add_band_options",
    "add_dynamic_pressure_option",
    "add_model_option",
    "add_out_option",
    "add_outputs_option",
    "add_overwrite_option",
    "aircraft_help",
    "aircraft_spec",
    "model_help",
    "parse_outputs",
    "resume_command",
]

DYNAMIC_PRESSURE_CHOICES = ("off", "auto")
"""``--dynamic-pressure``: ``off`` (the default) never conditions; ``auto`` where every
record measures airspeed (:mod:`downwash.estimation.dynamic_pressure`)."""

NOISE_MODEL_CHOICES = ("auto", *NOISE_MODELS)
"""The ``--noise-model`` choices of fit, sample and diagnose (auto: chosen from the residual)."""

OUTPUTS_TEXT = ",".join(OUTPUTS)
"""The outputs every model computes, as an ``--outputs`` value (``alpha,q,az``)."""

RECORD_HELP = "flight record: CSV (+ TOML sidecar), SIDPAC .mat or FVSysID file"
"""Help text of the positional record arguments."""

FORCE_CHECKS_HELP = ("proceed despite failed data checks: a record that looks mislabelled "
                     "(degrees in a radian column, an az column of the wrong sign, a unit or "
                     "sign the kinematic check refuses) or a fitted lift slope of the wrong sign")
"""Help text of ``--force`` where it overrides the data and plausibility checks."""

EXIT_NOT_CONVERGED = 3
"""Exit status of a sampling run (sample, sensitivity) that did not converge.

The result is written and its summary says so; 0 is a converged run, 2 a
user error, 130 an interruption (the command to resume is printed)."""

EXIT_STATUS_HELP = ("exit status: 0 done; 2 a user error (one line on stderr); "
                    f"{EXIT_NOT_CONVERGED} a sampling run (sample, sensitivity) that did not "
                    "converge within --steps (its result is written, its summary says so); "
                    "130 interrupted (Ctrl-C; sample and sensitivity print the --resume "
                    "command that continues)")
"""The exit statuses, for the help texts."""


def resume_command(argv: Sequence[str]) -> str:
    """The command line that continues an interrupted run: ``--resume`` added, restarts dropped.

    ``--overwrite`` would start over, so it is left out; everything else is
    kept as typed.

    Parameters
    ----------
    argv : sequence of str
        The command's arguments, without the program name.
    """
    words = [w for w in argv if w not in ("--overwrite", "--resume")]
    return " ".join(shlex.quote(w) for w in ["downwash", *words, "--resume"])


DEFAULT_MODEL = "unsteady-downwash"
"""The default ``--model`` of every command (simulate, fit, sample, diagnose, prior, ...)."""

DEFAULT_AIRCRAFT = "seed"
"""The aircraft of a command without a record (simulate, design, prior), by default."""


def add_model_option(parser: argparse.ArgumentParser, what: str = "model") -> None:
    """Add ``--model`` with the one default every command shares (:data:`DEFAULT_MODEL`)."""
    parser.add_argument("--model", default=DEFAULT_MODEL,
                        help=model_help(what) + f" (default {DEFAULT_MODEL})")


def add_aircraft_option(parser: argparse.ArgumentParser, extra: str = "") -> None:
    """Add ``--aircraft`` with the one default every command shares.

    A command given records flies the records' own aircraft (their sidecar or
    file); one without records flies :data:`DEFAULT_AIRCRAFT`. The option's
    value is None when not given; :func:`aircraft_spec` resolves it.
    """
    parser.add_argument("--aircraft", default=None,
                        help=aircraft_help(f"the record's; {DEFAULT_AIRCRAFT} without a "
                                           "record") + extra)


def aircraft_spec(value: str | None) -> str:
    """The ``--aircraft`` of a command without records: the given one or the default."""
    return DEFAULT_AIRCRAFT if value is None else value


def add_out_option(parser: argparse.ArgumentParser, help: str, *, required: bool = False,
                   metavar: str | None = None, default: str | None = None) -> None:
    """Add ``-o/--out``: every command's name for what it writes."""
    parser.add_argument("-o", "--out", required=required, metavar=metavar, default=default,
                        help=help)


class _RenamedOption(argparse.Action):
    """An option's earlier spelling: does what the new one does, and says so on stderr."""

    def __init__(self, option_strings, dest, *, new: str, flag: bool = False, **kwargs):
        if flag:
            kwargs["nargs"] = 0
        self.new = new
        self.flag = flag
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: {option_string} is the earlier spelling of {self.new}; "
              f"use {self.new} (the old one will go)", file=sys.stderr)
        if self.flag:
            values = True
        elif self.nargs == "+":
            values = (getattr(namespace, self.dest, None) or []) + list(values)
        setattr(namespace, self.dest, values)


def add_renamed_option(parser: argparse.ArgumentParser, old: str, new: str, *,
                       dest: str, flag: bool = False, **kwargs) -> None:
    """Accept an option's earlier spelling ``old`` for ``new``, with a one-line note.

    The old spelling is hidden from ``--help``; using it prints, on stderr,
    that it is the earlier spelling of ``new``, and then does what ``new``
    does, so that scripts keep working and their authors learn the new name.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    old, new : str
        The earlier and the current spelling (``"--max-steps"``, ``"--max-effects"``).
    dest : str
        The destination ``new`` stores into.
    flag : bool
        A switch (``store_true``) rather than an option with a value.
    **kwargs
        Passed on to :meth:`argparse.ArgumentParser.add_argument` (``type``, ``nargs``).
    """
    parser.add_argument(old, dest=dest, action=_RenamedOption, new=new, flag=flag, **kwargs)


def add_overwrite_option(parser: argparse.ArgumentParser, what: str, *,
                         force_alias: bool = False, group=None) -> None:
    """Add ``--overwrite`` (replace existing outputs).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    what : str
        What it replaces, for the help (``"an existing record"``).
    force_alias : bool
        Also accept ``--force`` (hidden, deprecated) for it: on commands that
        run no data check, where ``--force`` meant only this.
    group : argparse group, optional
        Where to add it (a mutually exclusive group).
    """
    target = parser if group is None else group
    target.add_argument("--overwrite", action="store_true", help=f"replace {what}")
    if force_alias:
        add_renamed_option(parser, "--force", "--overwrite", dest="overwrite", flag=True)


def add_outputs_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--outputs`` (the measured outputs to fit; default all the records share)."""
    parser.add_argument("--outputs", default=None, metavar="LIST",
                        help=f"comma-separated outputs to fit, a subset of {OUTPUTS_TEXT} "
                             "(and airspeed, theta for speed-attitude) (default: all the "
                             "records measure)")


def parse_outputs(text: str | None, allowed: Sequence[str] = ALL_OUTPUTS
                  ) -> list[str] | None:
    """The ``--outputs`` list, or None when not given.

    Raises
    ------
    SettingsError
        For an empty list or a name that is not an output.
    """
    if text is None:
        return None
    items = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in items if t not in allowed]
    if bad or not items:
        raise SettingsError(f"--outputs {text!r}: give a comma-separated subset of "
                            f"{','.join(allowed)}")
    return items


def model_help(what: str = "model") -> str:
    """Help text of a ``--model`` option, listing the base models and the effects.

    Read at call time, so effects registered after import are listed too.

    Parameters
    ----------
    what : str
        What the model is (``"model"``, ``"starting model"``).
    """
    return (f"{what}: a base ({', '.join(MODEL_NAMES)}; '-dimensional' appended for "
            f"Z/M derivatives) with optional '+EFFECT' terms ({', '.join(EFFECTS)}), "
            "e.g. quasi-steady+time-delay")


def aircraft_help(default: str) -> str:
    """Help text of an ``--aircraft`` option, naming the built-in aircraft.

    Parameters
    ----------
    default : str
        What is used without the option (``"seed"``, ``"the sidecar's"``).
    """
    return (f"built-in aircraft ({', '.join(builtin_names())}) or an aircraft TOML file "
            f"(default {default})")


def add_band_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--band LO HI`` and ``--drop-nan``: the analysis band and the records' NaN rows."""
    parser.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"),
                        help="analysis band [rad/s] (default: from the record)")
    parser.add_argument("--drop-nan", action="store_true",
                        help="drop NaN rows when the sampling stays even")


def add_dynamic_pressure_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--dynamic-pressure {off,auto}`` (the conditioning of fit, sample and diagnose)."""
    parser.add_argument("--dynamic-pressure", choices=DYNAMIC_PRESSURE_CHOICES, default="off",
                        help="auto: where every record measures airspeed, take the dynamic "
                             "pressure's change over the maneuver out of alpha, q and az "
                             "with a fit of the model (its second-order products with "
                             "the states move the derivatives with the input's sign); "
                             "off: the constant-coefficient model alone (default off)")
