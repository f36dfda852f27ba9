"""Failure modes of every command (issue 7): a clear line, exit status 2, nothing lost.

Each user error of the issue's list goes through ``downwash.cli.main`` and must
end with exit status 2 and exactly one line on stderr, ``downwash CMD: error:
...``, that names the file, the column or the parameter and the problem, with
no traceback; ``--debug`` lets the exception through. Writers are made to
fail in the middle of a write to check that nothing appears under the final
name. Numerical faults inside the model give -inf with a counted reason, never
NaN. The SIGKILL-and-resume test lives in tests/posterior/test_checkpoint.py.

Every registered command that reads records joins the record matrix: its
arguments are filled in from the parser. The command modules named in
:data:`RECORD_COMMAND_MODULES` must exist and register their command.
"""

from __future__ import annotations

import contextlib
import errno
import importlib.util
import io
import itertools
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from downwash.cli.common import EXIT_NOT_CONVERGED
from downwash.cli.main import build_parser, main
from downwash.errors import DownwashError, SettingsError

PRIORS = Path(__file__).resolve().parents[2] / "priors"
PRIOR = PRIORS / "seed-fixed-product.toml"  # for unsteady-downwash
MODEL = "unsteady-downwash"
QUICK = ("--steps", "40", "--check-every", "20", "--quiet")  # a sample run of a second or two


RECORD_COMMAND_MODULES = {"downwash.cli.fit": "fit", "downwash.cli.sample": "sample",
                          "downwash.cli.sensitivity": "sensitivity",
                          "downwash.cli.diagnose": "diagnose"}
"""The command modules whose command reads flight records, and the command each registers."""


def run(capsys, *argv):
    """Run the CLI in-process; return (exit status, stdout, stderr)."""
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def warning_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if ": warning: " in line]


def error_line(rc, err, *names, command: str | None = None) -> str:
    """Assert exit status 2 and one error line (after any warning lines) naming ``names``."""
    assert rc == 2, f"exit status {rc}, stderr:\n{err}"
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line not in warning_lines(err)]
    assert len(lines) == 1, f"expected one error line on stderr, got {len(lines)}:\n{err}"
    line = lines[0]
    if command is not None:
        assert line.startswith(f"downwash {command}: error: "), line
    for name in names:
        assert str(name) in line, f"{name!r} not named in {line!r}"
    return line


def only_error_line(rc, err, *names, command: str | None = None) -> str:
    """As :func:`error_line`, with no warning line either: exactly one line on stderr."""
    assert len(err.splitlines()) == 1, f"expected exactly one line on stderr:\n{err}"
    return error_line(rc, err, *names, command=command)


# --------------------------------------------------------------------- the bench
class Bench:
    """A folder with a good record, a result of it and the means to break copies of them."""

    def __init__(self, folder: Path) -> None:
        self.dir = folder
        self.rec = folder / "rec.csv"
        rc = main(["simulate", "--input", "3211", "--seed", "1", "--out", str(self.rec)])
        assert rc == 0
        self.lines = self.rec.read_text().splitlines()
        self.header = self.lines[0]
        self.sidecar = self.rec.with_suffix(".toml").read_text()
        self._names = itertools.count()
        self._run = None

    def fresh(self, suffix: str = ".csv", stem: str = "out") -> Path:
        """A path in the bench that does not exist yet."""
        return self.dir / f"{stem}{next(self._names)}{suffix}"

    def record(self, name: str, rows: list[str] | None = None, *, text: str | bytes | None = None,
               sidecar: str | None = "same", suffix: str = ".csv") -> Path:
        """Write a record (CSV text, or header + rows) and its sidecar; return the CSV path."""
        path = self.dir / f"{name}{suffix}"
        if text is None:
            text = "\n".join(rows if rows is not None else self.lines) + "\n"
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)
        if sidecar is not None:
            path.with_suffix(".toml").write_text(self.sidecar if sidecar == "same" else sidecar)
        return path

    def rows(self, change) -> list[str]:
        """The good record's lines with ``change(i, cells) -> cells`` applied to data row i."""
        out = [self.header]
        for i, line in enumerate(self.lines[1:]):
            out.append(",".join(change(i, line.split(","))))
        return out

    def sidecar_with(self, old: str, new: str) -> str:
        assert old in self.sidecar, old
        return self.sidecar.replace(old, new)

    @property
    def run_nc(self) -> Path:
        """A small posterior result of the good record (made once)."""
        if self._run is None:
            path = self.dir / "run.nc"
            with contextlib.redirect_stderr(io.StringIO()):  # its own warnings are not the case's
                rc = main(["sample", str(self.rec), "--model", MODEL, "--prior", str(PRIOR),
                           "--out", str(path), *QUICK])
            assert rc in (0, EXIT_NOT_CONVERGED)  # a quick run: converged or said not to be
            self._run = path
        return self._run


@pytest.fixture(scope="module")
def bench(tmp_path_factory) -> Bench:
    return Bench(tmp_path_factory.mktemp("failures"))


def _cell(i: int, cells: list[str], row: int, col: int, value: str) -> list[str]:
    if i == row:
        cells = list(cells)
        cells[col] = value
    return cells


# ------------------------------------------------------------ broken records
def _sidecar_syntax(b: Bench) -> tuple[Path, list]:
    text = b.sidecar + "[[[aircraft\n"
    line = len(b.sidecar.splitlines()) + 1
    path = b.record("sidecar_syntax", sidecar=text)
    return path, [path.with_suffix(".toml"), "TOML syntax error", f"line {line}"]


# id -> maker(bench) -> (path given to the command, substrings its error line must hold)
RECORD_CASES = {
    "missing-file": lambda b: (b.dir / "no_such.csv", [b.dir / "no_such.csv", "no such file"]),
    "directory": lambda b: ((b.dir / "folder.csv").mkdir(exist_ok=True) or b.dir / "folder.csv",
                            [b.dir / "folder.csv", "is a directory"]),
    "wrong-format-text": lambda b: (p := b.record("text", text="hello world\nno commas\n"),
                                    [p, "not a CSV flight record"]),
    "wrong-format-binary": lambda b: (p := b.record("binary", text=b"\x00\x01PK\x03\x04"),
                                      [p, "not a text file"]),
    "wrong-format-suffix": lambda b: (p := b.record("rec_txt", suffix=".txt"),
                                      [p, "unknown record format '.txt'"]),
    "wrong-format-mat": lambda b: (p := b.record("garbage", text=b"MATLAB" * 20, suffix=".mat",
                                                 sidecar=None),
                                   [p, "not a readable MATLAB .mat file"]),
    "empty-file": lambda b: (p := b.record("empty", text=""), [p, "file is empty"]),
    "header-without-units": lambda b: (
        p := b.record("no_units", ["time,elevator,alpha,q,az", *b.lines[1:]]),
        [p, "column 1 'time' has no unit"]),
    "unknown-unit": lambda b: (
        p := b.record("furlong", [b.header.replace("alpha [rad]", "alpha [furlong]"),
                                  *b.lines[1:]]),
        [p, "column 3", "unknown unit 'furlong'", "allowed: rad, deg"]),
    "unknown-channel": lambda b: (
        p := b.record("beta", [b.header.replace("alpha [rad]", "beta [rad]"), *b.lines[1:]]),
        [p, "column 3", "unknown channel 'beta'"]),
    "missing-elevator": lambda b: (
        p := b.record("no_elevator", [",".join(c for j, c in enumerate(line.split(",")) if j != 1)
                                      for line in b.lines]),
        [p, "missing required channel 'elevator'"]),
    "missing-outputs": lambda b: (
        p := b.record("no_outputs", [",".join(line.split(",")[:2]) for line in b.lines]),
        [p, "missing output"]),
    "nan-inside": lambda b: (
        p := b.record("nan_inside", b.rows(lambda i, c: _cell(i, c, 100, 2, "nan"))),
        [p, "column 'alpha [rad]'", "line 102", "sample 100", "t = 2 s", "inside the record"]),
    "inf-sample": lambda b: (
        p := b.record("inf", b.rows(lambda i, c: _cell(i, c, 300, 3, "-inf"))),
        [p, "column 'q [rad/s]'", "line 302", "t = 6 s"]),
    "empty-cell": lambda b: (
        p := b.record("blank", b.rows(lambda i, c: _cell(i, c, 7, 4, ""))),
        [p, "column 'az [m/s^2]'", "line 9"]),
    "time-not-increasing": lambda b: (
        p := b.record("backwards", b.rows(lambda i, c: _cell(i, c, 50, 0, "0.5"))),
        [p, "time does not increase at sample 50"]),
    "uneven-sampling": lambda b: (
        p := b.record("uneven", b.rows(lambda i, c: _cell(i, c, 200, 0, "4.005"))),
        [p, "uneven sampling", "4.005", "tolerance 1%"]),
    "too-short-for-band": lambda b: (p := b.record("short", b.lines[:41]), [p, "too short"]),
    "no-input-power": lambda b: (
        p := b.record("no_power", b.rows(lambda i, c: _cell(i, c, i, 1, "0.01"))),
        [p, "no elevator power"]),
    "sidecar-missing": lambda b: (p := b.record("no_sidecar", sidecar=None),
                                  [p, "missing sidecar", p.with_suffix(".toml")]),
    "sidecar-missing-key": lambda b: (
        p := b.record("sc_key", sidecar=b.sidecar_with("wing_area = 13.56  # [m^2]\n", "")),
        [p.with_suffix(".toml"), "[aircraft]", "missing key 'wing_area'"]),
    "sidecar-flight-missing-key": lambda b: (
        p := b.record("sc_flight", sidecar=b.sidecar_with("airspeed = 47.5  # [m/s]\n", "")),
        [p.with_suffix(".toml"), "[flight]", "missing key 'airspeed'"]),
    "sidecar-wrong-type": lambda b: (
        p := b.record("sc_type", sidecar=b.sidecar_with("wing_area = 13.56", 'wing_area = "big"')),
        [p.with_suffix(".toml"), "'wing_area' must be a number"]),
    "sidecar-negative-mass": lambda b: (
        p := b.record("sc_mass", sidecar=b.sidecar_with("mass = 941.1980645786279",
                                                        "mass = -941.2")),
        [p.with_suffix(".toml"), "'mass' must be positive", "-941.2"]),
    "sidecar-negative-inertia": lambda b: (
        p := b.record("sc_inertia", sidecar=b.sidecar_with("pitch_inertia = 2135.0",
                                                           "pitch_inertia = -2135.0")),
        [p.with_suffix(".toml"), "'pitch_inertia' must be positive"]),
    "sidecar-toml-syntax": _sidecar_syntax,
}


def subparsers() -> dict:
    """Command name -> its sub-parser, for every registered command."""
    import argparse

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def record_commands() -> list[str]:
    """Every registered command that reads flight records (positional RECORD)."""
    return sorted(name for name, p in subparsers().items()
                  if any(a.metavar == "RECORD" and not a.option_strings for a in p._actions))


def argv_with_record(bench: Bench, command: str, record: Path) -> list[str]:
    """A command line that is valid except (perhaps) for ``record``, from the command's parser."""
    argv = [command, str(record)]
    for action in subparsers()[command]._actions:
        if "--prior" in action.option_strings and not action.required:
            argv += ["--prior", str(PRIOR)]  # sensitivity: at least one, checked in the code
            continue
        if not action.option_strings or not action.required:
            continue
        flag = action.option_strings[-1]
        if flag == "--model":
            argv += [flag, MODEL]
        elif flag in ("--prior", "--priors"):
            argv += [flag, str(PRIOR)]
        elif flag in ("--out", "--output"):
            argv += [flag, str(bench.fresh(".nc" if command == "sample" else "", stem="o"))]
        else:
            pytest.skip(f"{command}: does not know how to fill the required option {flag}")
    if command in ("sample", "sensitivity"):
        argv += ["--steps", "40", "--check-every", "20"]
    for action in subparsers()[command]._actions:
        if "--quiet" in action.option_strings:
            argv.append("--quiet")
    return argv


def test_every_record_command_module_exists_and_is_registered():
    commands = record_commands()
    for module, name in RECORD_COMMAND_MODULES.items():
        assert importlib.util.find_spec(module) is not None, f"{module} does not exist"
        assert name in commands, f"{module} exists but '{name}' is not a command reading RECORD"


def test_every_command_module_adds_its_parser():
    """Each command module of downwash.cli has one add_<name>_parser, in ADD_PARSERS.

    Not commands: main, common and options (the option vocabulary).
    """
    cli_main = importlib.import_module("downwash.cli.main")
    folder = Path(cli_main.__file__).parent
    modules = sorted(p.stem for p in folder.glob("*.py")
                     if p.stem not in ("__init__", "__main__", "main", "common", "options"))
    assert {"fit", "sample", "diagnose"} <= set(modules)
    added = {f.__module__ for f in cli_main.ADD_PARSERS}
    for name in modules:
        module = importlib.import_module(f"downwash.cli.{name}")
        adder = getattr(module, f"add_{name}_parser", None)
        assert callable(adder), f"downwash.cli.{name} has no add_{name}_parser(subparsers)"
        assert module.__name__ in added, f"add_{name}_parser is not in cli.main.ADD_PARSERS"


@pytest.mark.parametrize("case", list(RECORD_CASES))
@pytest.mark.parametrize("command", record_commands())
def test_bad_record_is_one_line(bench, capsys, command, case):
    path, names = RECORD_CASES[case](bench)
    rc, _, err = run(capsys, *argv_with_record(bench, command, path))
    only_error_line(rc, err, *names, command=command)


@pytest.mark.parametrize("case", ["missing-file", "nan-inside", "sidecar-negative-mass",
                                  "too-short-for-band", "wrong-format-mat"])
def test_debug_shows_the_traceback(bench, case):
    path, _ = RECORD_CASES[case](bench)
    with pytest.raises(DownwashError, match=path.stem):
        main(["--debug", "fit", str(path), "--model", "quasi-steady"])


def test_unreadable_file_by_permission(bench, capsys):
    path = bench.record("locked")
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            pytest.skip("running as root: file permissions do not stop reading "
                        "(test_unreadable_file_os_error covers the same path)")
        rc, _, err = run(capsys, "fit", path, "--model", "quasi-steady")
        only_error_line(rc, err, path, "cannot read", command="fit")
    finally:
        path.chmod(0o644)


@pytest.mark.parametrize("which", ["record", "sidecar", "prior"])
def test_unreadable_file_os_error(bench, capsys, monkeypatch, which):
    """An OS refusal to read (EACCES), raised even as root by patching the read."""
    path = bench.record(f"denied_{which}")
    target = {"record": path, "sidecar": path.with_suffix(".toml"), "prior": PRIOR}[which]
    real = Path.read_bytes

    def read_bytes(self):
        if self == target:
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return real(self)

    monkeypatch.setattr(Path, "read_bytes", read_bytes)
    rc, _, err = run(capsys, "sample", path, "--model", MODEL, "--prior", PRIOR,
                     "--out", bench.fresh(".nc"), *QUICK)
    only_error_line(rc, err, target, "Permission denied", command="sample")


# ----------------------------------------------------------------- warnings, --drop-nan
def _degrees(bench: Bench) -> Path:
    deg = np.rad2deg(1.0)

    def change(i, c):
        return [c[0], repr(float(float(c[1]) * deg)), repr(float(float(c[2]) * deg)), *c[3:]]

    return bench.record("degrees", bench.rows(change))


def test_degrees_in_radians_is_an_error_with_evidence(bench, capsys):
    """A record in degrees labelled radians: one error line naming file and column."""
    path = _degrees(bench)
    rc, _, err = run(capsys, "fit", path, "--model", "quasi-steady", "--json")
    error_line(rc, err, path, "column alpha [rad]", "degrees labelled radians", "--force",
               command="fit")


def test_degrees_in_radians_forced_warns_per_column_and_runs(bench, capsys):
    path = _degrees(bench)
    rc, out, err = run(capsys, "fit", path, "--model", "quasi-steady", "--json", "--force")
    assert rc == 0, err
    assert json.loads(out)["model"] == "quasi-steady"
    lines = err.splitlines()
    assert lines == warning_lines(err) and len(lines) >= 2, err
    for line, column in zip(lines, ("alpha [rad]", "elevator [rad]"), strict=False):
        assert line.startswith(f"downwash fit: warning: {path}: column {column} reaches ")
        assert line.endswith("looks like degrees labelled radians")


def test_degree_error_is_one_line_in_a_real_process(bench):
    """Outside pytest's warning capture too: one line, exit 2; no loader warnings before it."""
    path = _degrees(bench)
    proc = subprocess.run([sys.executable, "-m", "downwash.cli", "fit", str(path), "--model",
                           "quasi-steady", "--json"], capture_output=True, text=True,
                          timeout=120, check=False)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and "error: " in lines[0] and "degrees labelled radians" in lines[0]
    assert "Traceback" not in proc.stderr and "warnings.warn" not in proc.stderr


def test_drop_nan_says_what_it_dropped(bench, capsys):
    path = bench.record("nan_ends", bench.rows(
        lambda i, c: _cell(i, c, 0, 2, "nan") if i == 0 else _cell(i, c, 1000, 3, "inf")))
    rc, _, err = run(capsys, "fit", path, "--model", "quasi-steady", "--json")
    error_line(rc, err, path, "line 2", "leading or trailing", "--drop-nan", command="fit")
    rc, _, err = run(capsys, "fit", path, "--model", "quasi-steady", "--json", "--drop-nan")
    assert rc == 0, err
    (line,) = err.splitlines()
    assert line == (f"downwash fit: warning: {path}: dropped 1 leading and 1 trailing row(s) "
                    "with non-finite values (drop_nan=True); the record now spans t = 0.02 "
                    "to 19.98 s")


def test_drop_nan_refuses_a_gap(bench, capsys):
    path, _ = RECORD_CASES["nan-inside"](bench)
    rc, _, err = run(capsys, "fit", path, "--model", "quasi-steady", "--drop-nan")
    only_error_line(rc, err, path, "would create a gap", "line 102", "t = 2 s", command="fit")


# ------------------------------------------------------------------ fit settings
@pytest.mark.parametrize(("extra", "names"), [
    (("--fix", "CL_alpha=nan"), ["--fix 'CL_alpha=nan'", "finite"]),
    (("--fix", "CL_alpha"), ["--fix 'CL_alpha'", "NAME=VALUE"]),
    (("--fix", "Cz_beta=1"), ["Cz_beta"]),
    (("--fix", "CL_alpha=1e308"), ["maximum-likelihood fit failed", "may be extreme"]),
    (("--model", "quasi-steady-dimensional", "--tie"), ["--tie", "non-dimensional"]),
    (("--aircraft", "no_plane.toml"), ["no_plane.toml", "no such aircraft file"]),
], ids=["fix-not-finite", "fix-no-value", "fix-unknown", "fix-extreme", "tie-dimensional",
        "aircraft-missing"])
def test_bad_fit_setting(bench, capsys, extra, names):
    argv = ["fit", bench.rec, *extra]
    if "--model" not in extra:
        argv += ["--model", "quasi-steady"]
    rc, _, err = run(capsys, *argv)
    only_error_line(rc, err, *names, command="fit")


# ----------------------------------------------------------------------- bands
@pytest.mark.parametrize(("band", "names"), [
    (("0.5", "500"), ["band 0.5..500", "above the Nyquist frequency 157 rad/s"]),
    (("0.01", "5"), ["band 0.01..5", "below 2 pi/T = 0.314 rad/s", "20 s record"]),
    (("5", "1"), ["band 5..1", "0 < low < high"]),
    (("nan", "5"), ["band nan..5"]),
    (("1", "1.2"), ["[1, 1.2]", "holds no frequency"]),
], ids=["above-nyquist", "below-1/T", "reversed", "nan", "no-frequency"])
@pytest.mark.parametrize("command", ["fit", "sample"])
def test_bad_band(bench, capsys, command, band, names):
    argv = argv_with_record(bench, command, bench.rec)
    rc, _, err = run(capsys, *argv, "--band", *band)
    only_error_line(rc, err, *names, command=command)


def test_record_too_short_for_the_requested_band(bench, capsys):
    path = bench.record("two_seconds", bench.lines[:102])  # 2 s: 2 pi/T = 3.14 rad/s
    rc, _, err = run(capsys, "fit", path, "--model", "quasi-steady", "--band", "1", "10")
    only_error_line(rc, err, path, "below 2 pi/T = 3.14 rad/s", "2 s record", command="fit")


# ------------------------------------------------------------------ prior files
def _prior(bench: Bench, name: str, old: str | None = None, new: str = "",
           text: str | None = None) -> Path:
    good = PRIOR.read_text()
    if text is None:
        assert old is None or old in good, old
        text = good if old is None else good.replace(old, new, 1)
    path = bench.dir / f"{name}.toml"
    path.write_text(text)
    return path


def _syntax_prior(bench: Bench):
    good = PRIOR.read_text().splitlines()
    line = good.index("mu = 4.5") + 1
    path = _prior(bench, "p_syntax", "mu = 4.5", "mu = = 4.5")
    return path, ["TOML syntax error", f"line {line}"]


_CL_ALPHA = 'distribution = "Normal"\nmu = 4.5\nsigma = 2.0'
PRIOR_CASES = {
    "missing-file": lambda b: (b.dir / "no_prior.toml", ["no such prior file"]),
    "empty-file": lambda b: (_prior(b, "p_empty", text=""), ["missing key 'model'"]),
    "unknown-distribution": lambda b: (
        _prior(b, "p_cauchy", 'distribution = "Normal"\nmu = 4.5',
               'distribution = "Cauchy"\nmu = 4.5'),
        ["[parameters.CL_alpha]", "unknown distribution 'Cauchy'"]),
    "bad-bounds": lambda b: (
        _prior(b, "p_bounds", _CL_ALPHA, 'distribution = "Uniform"\nminimum = 10.0\n'
                                          "maximum = 1.0"),
        ["[parameters.CL_alpha]", "maximum 1 <= minimum 10"]),
    "bad-scale": lambda b: (_prior(b, "p_sigma", "sigma = 2.0", "sigma = -2.0"),
                            ["[parameters.CL_alpha]", "sigma -2 <= 0"]),
    "wrong-type": lambda b: (_prior(b, "p_type", "sigma = 2.0", 'sigma = "two"'),
                             ["[parameters.CL_alpha]", "'sigma' must be a number"]),
    "parameter-not-in-model": lambda b: (
        _prior(b, "p_extra", text=PRIOR.read_text() + '\n[parameters.Cz_beta]\n'
               'distribution = "Normal"\nmu = 0.0\nsigma = 1.0\n'),
        ["unknown parameter(s) 'Cz_beta'"]),
    "missing-parameter": lambda b: (
        _prior(b, "p_missing", text=_drop_table(PRIOR.read_text(), "Cm_q")),
        ["missing [parameters.Cm_q]"]),
    "toml-syntax": _syntax_prior,
    "other-model": lambda b: (PRIORS / "seed-quasi-steady.toml",
                              ["for model 'quasi-steady'", MODEL]),
}
"""An ML estimate outside the prior is not among them: sample warns, naming the parameter and
its bound, and starts from the maximum a posteriori point
(tests/priors/test_aircraft_priors.py)."""


def _drop_table(text: str, name: str) -> str:
    """The prior text without its [parameters.NAME] table."""
    out, skip = [], False
    for line in text.splitlines():
        if line.startswith("["):
            skip = line.strip() == f"[parameters.{name}]"
        if not skip:
            out.append(line)
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("case", list(PRIOR_CASES))
def test_bad_prior_is_one_line(bench, capsys, case):
    path, names = PRIOR_CASES[case](bench)
    out = bench.fresh(".nc")
    rc, _, err = run(capsys, "sample", bench.rec, "--model", MODEL, "--prior", path,
                     "--out", out, *QUICK)
    only_error_line(rc, err, path, *names, command="sample")
    assert not out.exists()


def test_bad_prior_debug(bench):
    path, _ = PRIOR_CASES["bad-bounds"](bench)
    with pytest.raises(DownwashError, match=r"maximum 1 <= minimum 10"):
        main(["--debug", "sample", str(bench.rec), "--model", MODEL, "--prior", str(path),
              "--out", str(bench.fresh(".nc")), *QUICK])


# ------------------------------------------------------------- sampler settings
@pytest.mark.parametrize(("extra", "names"), [
    (("--walkers", "11"), ["--walkers 11", "fewer than twice the 6 sampled parameters",
                           "at least 12"]),
    (("--walkers", "0"), ["--walkers 0"]),
    (("--steps", "0"), ["--steps 0", "at least 1"]),
    (("--steps", "-3"), ["--steps -3"]),
    (("--check-every", "0"), ["check_every", "at least 1"]),
    (("--seed", "-1"), ["--seed", "-1"]),
    (("--walkers", "x"), ["--walkers", "'x'"]),
], ids=["walkers-too-few", "walkers-zero", "steps-zero", "steps-negative", "check-every-zero",
        "seed-negative", "walkers-not-a-number"])
def test_bad_sampler_setting(bench, capsys, extra, names):
    out = bench.fresh(".nc")
    rc, _, err = run(capsys, "sample", bench.rec, "--model", MODEL, "--prior", PRIOR,
                     "--out", out, "--quiet", "--steps", "40", "--check-every", "20", *extra)
    only_error_line(rc, err, *names)
    assert not out.exists() and not out.with_name(out.stem + ".checkpoint.h5").exists()


# ---------------------------------------------------------------- simulate settings
def _aircraft_file(bench: Bench, name: str, old: str | None = None, new: str = "") -> Path:
    text = bench.sidecar.split("[aircraft]", 1)[1]
    text = "[aircraft]" + text
    if old is not None:
        assert old in text, old
        text = text.replace(old, new)
    path = bench.dir / f"{name}.toml"
    path.write_text(text)
    return path


SIMULATE_CASES = {
    "aircraft-missing": lambda b: (["--aircraft", b.dir / "no_plane.toml"],
                                   ["no_plane.toml", "no such aircraft file"]),
    "aircraft-not-toml": lambda b: (
        ["--aircraft", (p := b.dir / "plane_csv.toml", p.write_text(b.header + "\n"))[0]],
        ["plane_csv.toml", "TOML syntax error", "line 1"]),
    "aircraft-empty": lambda b: (
        ["--aircraft", (p := b.dir / "plane_empty.toml", p.write_text(""))[0]],
        ["plane_empty.toml", "missing table [aircraft]"]),
    "aircraft-negative-mass": lambda b: (
        ["--aircraft", _aircraft_file(b, "plane_mass", "mass = 941.1980645786279", "mass = -1.0")],
        ["plane_mass.toml", "'mass' must be positive"]),
    "aircraft-negative-inertia": lambda b: (
        ["--aircraft", _aircraft_file(b, "plane_iy", "pitch_inertia = 2135.0",
                                      "pitch_inertia = -1.0")],
        ["plane_iy.toml", "'pitch_inertia' must be positive"]),
    "aircraft-wrong-type": lambda b: (
        ["--aircraft", _aircraft_file(b, "plane_type", "wing_chord = 1.34", "wing_chord = [1]")],
        ["plane_type.toml", "'wing_chord' must be a number"]),
    "aircraft-no-flight": lambda b: (
        ["--aircraft", _aircraft_file(b, "plane_noflight", "[flight]", "[ignored]")],
        ["plane_noflight.toml"]),
    "dt-zero": lambda b: (["--dt", "0"], ["--dt 0"]),
    "duration-nan": lambda b: (["--duration", "nan"], ["--duration nan"]),
    "too-many-samples": lambda b: (["--dt", "1e-9"], ["--duration 20 / --dt 1e-09", "samples"]),
    "too-few-samples": lambda b: (["--duration", "0.5", "--dt", "0.05"], ["only 11 samples"]),
    "set-unknown-parameter": lambda b: (["--set", "Cz_beta=1"], ["--set", "Cz_beta"]),
    "set-not-finite": lambda b: (["--set", "Cm_q=nan"], ["Cm_q=nan", "finite"]),
    "set-overflows": lambda b: (["--set", "Cm_alpha=1e308"], ["Cm_alpha=1e+308", "non-finite"]),
    "unknown-model": lambda b: (["--model", "warp-drive"], ["warp-drive"]),
    "unknown-output": lambda b: (["--outputs", "alpha,beta"], ["beta"]),
    "bad-noise": lambda b: (["--noise", "alpha=-1"], ["alpha", ">= 0"]),
    "seed-negative": lambda b: (["--seed", "-1"], ["--seed", "-1"]),
    "input-file-missing": lambda b: (["--input", b.dir / "no_input.csv"], ["no_input.csv"]),
    "out-not-csv": lambda b: (["--out", b.dir / "rec.txt"], ["rec.txt", ".csv"]),
}


@pytest.mark.parametrize("case", list(SIMULATE_CASES))
def test_bad_simulate_setting(bench, capsys, case):
    extra, names = SIMULATE_CASES[case](bench)
    out = bench.fresh(".csv")
    rc, _, err = run(capsys, "simulate", "--out", out, *extra)
    only_error_line(rc, err, *names)
    assert not out.exists() and not out.with_suffix(".toml").exists()


# ------------------------------------------------------------------ result files
def _foreign_netcdf(b: Bench) -> Path:
    import xarray as xr

    path = b.dir / "foreign.nc"
    xr.Dataset({"x": ("t", np.arange(3.0))}).to_netcdf(path, engine="netcdf4")
    return path


def _truncated_run(b: Bench) -> Path:
    data = b.run_nc.read_bytes()
    path = b.dir / "truncated.nc"
    path.write_bytes(data[: len(data) // 3])
    return path


RUN_CASES = {
    "missing-file": lambda b: (b.dir / "no_run.nc", ["no such result file"]),
    "empty-file": lambda b: ((b.dir / "empty.nc").write_bytes(b"") or b.dir / "empty.nc",
                             ["not a readable NetCDF result"]),
    "wrong-format": lambda b: (b.rec, ["not a readable NetCDF result"]),
    "truncated": lambda b: (_truncated_run(b), ["not a readable NetCDF result"]),
    "not-a-downwash-result": lambda b: (_foreign_netcdf(b), ["not a downwash posterior"]),
}


@pytest.mark.parametrize("case", list(RUN_CASES))
@pytest.mark.parametrize("command", ["summary", "corner", "bode"])
def test_bad_result_file_is_one_line(bench, capsys, command, case):
    path, names = RUN_CASES[case](bench)
    out = bench.fresh(".png")
    extra = [] if command == "summary" else ["-o", out]
    rc, _, err = run(capsys, command, path, *extra)
    only_error_line(rc, err, path, *names, command=command)
    assert not out.exists()


@pytest.mark.parametrize(("extra", "names"), [
    (("--draws", "0"), ["--draws 0"]),
    (("--maneuver", "3"), ["--maneuver 3", "1 maneuver"]),
    (("--maneuver", "-1"), ["--maneuver -1"]),
], ids=["draws-zero", "maneuver-out-of-range", "maneuver-negative"])
def test_bad_bode_setting(bench, capsys, extra, names):
    out = bench.fresh(".png")
    rc, _, err = run(capsys, "bode", bench.run_nc, "-o", out, *extra)
    only_error_line(rc, err, *names, command="bode")
    assert not out.exists()


# -------------------------------------------------------------- argparse errors
@pytest.mark.parametrize("command", sorted(subparsers()))
def test_unknown_option_is_one_line_for_every_command(capsys, command):
    rc, _, err = run(capsys, command, "--no-such-option")
    line = only_error_line(rc, err)
    # argparse names the missing required arguments first, else the unknown option
    assert "--no-such-option" in line or "arguments are required" in line, line


def test_reproduce_and_demo_user_errors(bench, capsys):
    rc, _, err = run(capsys, "reproduce", "--json", "extra-argument")
    only_error_line(rc, err, "extra-argument")
    rc, _, err = run(capsys, "demo", "--seed", "many")
    only_error_line(rc, err, "--seed", "many")
    blocker = bench.dir / "demo-is-a-file"
    blocker.write_text("precious\n")
    for extra in ([], ["--overwrite"]):
        rc, _, err = run(capsys, "demo", "--out", blocker, "--quick", "--quiet", *extra)
        only_error_line(rc, err, blocker, command="demo")
        assert blocker.read_text() == "precious\n"
    rc, _, err = run(capsys, "demo", "--out", blocker / "sub", "--quick", "--quiet")
    only_error_line(rc, err, blocker, command="demo")


# ------------------------------------------------------------------ output paths
def test_sample_refuses_to_overwrite_a_result(bench, capsys):
    out = bench.fresh(".nc")
    out.write_bytes(b"an earlier result")
    rc, _, err = run(capsys, "sample", bench.rec, "--model", MODEL, "--prior", PRIOR,
                     "--out", out, *QUICK)
    only_error_line(rc, err, out, "exists", "--overwrite", command="sample")
    assert out.read_bytes() == b"an earlier result"


def test_sample_never_writes_over_an_input(bench, capsys):
    rec_nc = bench.dir / "recording.nc"  # a 'record' named like a result
    rec_nc.write_bytes(b"flight data")
    for extra in ([], ["--overwrite"]):
        rc, _, err = run(capsys, "sample", rec_nc, "--model", MODEL, "--prior", PRIOR,
                         "--out", rec_nc, *QUICK, *extra)
        only_error_line(rc, err, rec_nc, "refusing to write over an input file")
        assert rec_nc.read_bytes() == b"flight data"


@pytest.mark.parametrize("command", ["corner", "bode"])
def test_plot_never_writes_over_its_result(bench, capsys, command):
    before = bench.run_nc.read_bytes()
    for extra in ([], ["--overwrite"]):
        rc, _, err = run(capsys, command, bench.run_nc, "-o", bench.run_nc, *extra)
        only_error_line(rc, err, bench.run_nc, "refusing to write over an input file")
    assert bench.run_nc.read_bytes() == before


def test_corner_refuses_to_overwrite_then_force_replaces(bench, capsys):
    out = bench.fresh(".png")
    out.write_bytes(b"old figure")
    rc, _, err = run(capsys, "corner", bench.run_nc, "-o", out)
    only_error_line(rc, err, out, "exists", command="corner")
    assert out.read_bytes() == b"old figure"
    rc, _, err = run(capsys, "corner", bench.run_nc, "-o", out, "--overwrite")
    assert rc == 0, err
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("which", ["aircraft", "input"])
def test_simulate_never_writes_over_its_aircraft_or_input_file(bench, capsys, which):
    if which == "aircraft":
        source = _aircraft_file(bench, "plane")
        extra = ["--aircraft", source]
        out = source.with_suffix(".csv")  # its sidecar would be the aircraft file
    else:
        source = bench.dir / "stick.csv"
        source.write_text("time [s],elevator [deg]\n"
                          + "".join(f"{0.02 * i:.2f},{1.0 if 50 <= i < 100 else 0.0}\n"
                                    for i in range(1000)))
        extra = ["--input", source]
        out = source
    before = source.read_text()
    for force in ([], ["--overwrite"]):
        rc, _, err = run(capsys, "simulate", "--out", out, *extra, *force)
        only_error_line(rc, err, "refusing to write over an input file", command="simulate")
        assert source.read_text() == before


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


@pytest.mark.parametrize("writer", ["_write_csv", "_write_sidecar"])
def test_simulate_write_is_atomic(capsys, monkeypatch, tmp_path, writer):
    """The disk fills half-way through the CSV or the sidecar: neither file appears."""
    import downwash.records.csvformat as dio

    real = getattr(dio, writer)

    def half_then_fail(path, content):
        real(path, content)
        data = Path(path).read_bytes()
        Path(path).write_bytes(data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(dio, writer, half_then_fail)
    out = tmp_path / "rec.csv"
    rc, _, err = run(capsys, "simulate", "--out", out)
    only_error_line(rc, err, "No space left on device", command="simulate")
    assert list(tmp_path.iterdir()) == [], "a half-written file or a temporary file is left"


def test_sample_write_is_atomic_and_the_run_is_not_lost(bench, capsys, monkeypatch, tmp_path):
    import xarray as xr

    real = xr.DataTree.to_netcdf

    def half_then_fail(self, path, *args, **kwargs):
        real(self, path, *args, **kwargs)
        data = Path(path).read_bytes()
        Path(path).write_bytes(data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    out = tmp_path / "run.nc"
    argv = ["sample", bench.rec, "--model", MODEL, "--prior", PRIOR, "--out", out, *QUICK]
    monkeypatch.setattr(xr.DataTree, "to_netcdf", half_then_fail)
    rc, _, err = run(capsys, *argv)
    only_error_line(rc, err, "No space left on device", command="sample")
    assert not out.exists(), "a half-written result under the final name"
    assert _leftovers(tmp_path) == []
    checkpoint = tmp_path / "run.checkpoint.h5"
    assert checkpoint.is_file(), "the finished chain was lost with the failed write"
    monkeypatch.setattr(xr.DataTree, "to_netcdf", real)
    rc, _, err = run(capsys, *argv, "--resume")
    assert rc in (0, EXIT_NOT_CONVERGED), err
    tree = xr.open_datatree(out, engine="netcdf4")
    assert int(tree.attrs["resumed_at"]) == 40 and int(tree.attrs["n_steps"]) == 40


def test_figure_write_is_atomic(bench, capsys, monkeypatch):
    from matplotlib.figure import Figure

    real = Figure.savefig

    def half_then_fail(self, fname, *args, **kwargs):
        real(self, fname, *args, **kwargs)
        data = Path(fname).read_bytes()
        Path(fname).write_bytes(data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device", str(fname))

    monkeypatch.setattr(Figure, "savefig", half_then_fail)
    out = bench.fresh(".png", stem="figure")
    rc, _, err = run(capsys, "corner", bench.run_nc, "-o", out)
    only_error_line(rc, err, "No space left on device", command="corner")
    assert not out.exists()
    out.write_bytes(b"the old figure")
    rc, _, err = run(capsys, "bode", bench.run_nc, "-o", out, "--overwrite", "--draws", "5")
    only_error_line(rc, err, "No space left on device", command="bode")
    assert out.read_bytes() == b"the old figure", "--overwrite replaced the old file before success"
    assert not [p for p in _leftovers(bench.dir) if p.startswith(f".{out.name}")]


# -------------------------------------------------------------- numerical faults
def _log_posterior(model_name: str, prior_kind: str):
    from downwash.aircraft import SEED_TRUTH, builtin_aircraft
    from downwash.estimation import fit
    from downwash.likelihood import JointLikelihood, SpectrumLikelihood
    from downwash.models import build_model
    from downwash.posterior import LogPosterior
    from downwash.priors import parse_prior
    from downwash.simulation import simulate
    from downwash.spectra import record_spectrum

    aircraft, flight = builtin_aircraft("seed")
    truth_model = build_model(MODEL, aircraft, flight)
    rec = simulate(truth_model, SEED_TRUTH, input="3211", seed=3)
    model = build_model(model_name, aircraft, flight)
    table = ('distribution = "Uniform"\nminimum = -1e300\nmaximum = 1e300\n'
             if prior_kind == "wide" else 'distribution = "Normal"\nmu = 0.0\nsigma = 30.0\n')
    text = f'model = "{model.name}"\n' + "".join(f"[parameters.{p}]\n{table}"
                                                 for p in model.parameter_names)
    prior = parse_prior(text, f"{prior_kind}.toml", model.parameter_names)
    spectrum = record_spectrum(rec, (0.4, 10.0))
    post = LogPosterior(JointLikelihood([SpectrumLikelihood(spectrum, model)]), prior)
    if model.dimensional:
        centre = np.array([fit(spectrum, model).values[p] for p in model.parameter_names])
    else:  # the truth; effects nearly off
        centre = np.array([SEED_TRUTH.get(p, 0.01) for p in model.parameter_names])
    return post, centre


EXTREMES = np.array([0.0, 1e-300, -1e-300, 1e300, -1e300, 1e154, -1e154, 1e20, -1e20,
                     7.1e2, -7.1e2, 1e3, 50.0, -50.0])


# sampling.LogPosterior._stable forms the 2x2 determinant outside np.errstate, so numpy
# warns on these points before counting them (the result is right: -inf, counted)
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning",
                            "ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("prior_kind", ["wide", "normal"])
@pytest.mark.parametrize("model_name", [
    "quasi-steady", MODEL, "downwash-lag", "indicial-lift",
    f"{MODEL}+time-delay+actuator-lag+alpha-vane-offset+accelerometer-offset+alpha-dot",
    "quasi-steady-dimensional"])
def test_numerical_faults_give_counted_minus_inf_never_nan(model_name, prior_kind):
    post, centre = _log_posterior(model_name, prior_kind)
    rng = np.random.default_rng(7)
    theta = np.tile(centre, (3000, 1))
    hit = rng.random(theta.shape) < 0.3
    theta[hit] = rng.choice(EXTREMES, int(hit.sum()))
    theta[:10] = centre  # some sane walkers in the same call
    out = post(theta)
    assert out.shape == (3000, 3)
    assert not np.isnan(out).any(), "NaN in the log-posterior, log-likelihood or log-prior"
    assert not np.isposinf(out).any()
    rejected = np.isneginf(out[:, 0])
    assert sum(post.counts.values()) == int(rejected.sum()), post.counts
    assert np.isfinite(out[:10]).all(), "a sane walker was rejected"
    assert post.counts["unstable"] > 0


def test_overflowing_response_is_counted_non_finite():
    """Stable, inside the prior, but the response overflows: -inf, counted 'non_finite'."""
    post, centre = _log_posterior("quasi-steady", "wide")
    names = list(post.names)
    theta = np.tile(centre, (4, 1))
    theta[0, names.index("Cm_delta_e")] = -1e300
    theta[1, names.index("Cm_delta_e")] = 1e300
    theta[2, names.index("CL_delta_e")] = 1e300
    out = post(theta)
    assert not np.isnan(out).any()
    assert np.isneginf(out[:3, :2]).all() and np.isfinite(out[3]).all()
    assert np.isfinite(out[:, 2]).all(), "the log-prior of these points is finite"
    assert post.counts == {"outside_prior": 0, "unstable": 0, "non_finite": 3}


def test_vortex_kernel_is_finite_at_large_arguments():
    """exp(-z) Ei(z) on the imaginary axis stays bounded (z = j omega t0 up to 1e300)."""
    from downwash.models.effects import vortex_downwash_shape

    omega = np.logspace(-3, 300, 400)
    shape = vortex_downwash_shape(omega, F=1.4636, G=0.53, H=0.065, chord=1.34, tail_arm=4.4,
                                  airspeed=47.5)
    assert np.isfinite(shape).all()


def test_result_records_the_rejection_counts(bench):
    import xarray as xr

    tree = xr.open_datatree(bench.run_nc, engine="netcdf4")
    counts = json.loads(tree.attrs["rejections"])
    assert set(counts) == {"outside_prior", "unstable", "non_finite"}
    assert all(isinstance(v, int) and v >= 0 for v in counts.values())
    lp = np.asarray(tree["sample_stats"]["lp"].values)
    assert not np.isnan(lp).any()


# --------------------------------------------------------------- subprocess
def test_user_error_in_a_real_process(bench):
    missing = bench.dir / "gone.csv"
    cmd = [sys.executable, "-m", "downwash.cli", "fit", str(missing), "--model", "quasi-steady"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2
    assert proc.stderr == f"downwash fit: error: {missing}: no such file\n"
    debug = subprocess.run([*cmd[:3], "--debug", *cmd[3:]], capture_output=True, text=True,
                           timeout=120, check=False)
    assert debug.returncode == 1
    assert "Traceback" in debug.stderr and "RecordError" in debug.stderr


# ---------------------------------------------------------------- fuzzing the CLI
FIX = ["CL_alpha=5", "Cm_q=-15", "CL_alpha=nan", "Cz_beta=1", "CL_alpha", "CL_alpha=1e308",
       "downwash_product=0.3", "Cm_alpha=x"]
MODELS = ["quasi-steady", MODEL, "downwash-lag", "quasi-steady+time-delay",
          "quasi-steady-dimensional", "warp-drive", "", "quasi-steady+"]
NUMBERS = ["0.5", "8", "12", "0", "-1", "nan", "inf", "1e9", "x", "1.2", "3"]


def _options(spec: dict) -> st.SearchStrategy[list[str]]:
    """Lists of flags with values drawn from ``spec`` (flag -> values, or None for a switch)."""
    def one(flag):
        values = spec[flag]
        if values is None:
            return st.just([flag])
        if isinstance(values, int):  # nargs
            return st.lists(st.sampled_from(NUMBERS), min_size=values,
                            max_size=values).map(lambda v: [flag, *v])
        return st.sampled_from(values).map(lambda v: [flag, v])

    return st.lists(st.sampled_from(sorted(spec)).flatmap(one), max_size=5).map(
        lambda groups: [token for g in groups for token in g])


RECORD_KINDS = ["good", "good", "good", "missing", "empty", "nan-ends", "degrees", "short",
                "no-az", "sidecar"]
FIT_OPTIONS = {"--fix": FIX, "--tie": None, "--band": 2, "--drop-nan": None, "--json": None,
               "--aircraft": ["seed", "AIRCRAFT-MISSING", "AIRCRAFT-BAD"]}
SIM_OPTIONS = {"--model": MODELS, "--input": ["doublet", "3211", "multisine", "bogus"],
               "--amplitude-deg": ["2", "0", "-3", "nan", "1e300", "x"],
               "--noise": ["realistic", "none", "alpha=0.01", "alpha=-1", "beta=1", "q=x", ""],
               "--seed": ["0", "7", "-1", "x", "99999999999999999999"],
               "--duration": ["20", "3", "0.5", "0", "-1", "nan", "inf", "1e12"],
               "--dt": ["0.02", "0.05", "0", "-0.02", "nan", "1e-12", "5"],
               "--outputs": ["alpha,q,az", "q", "alpha,q", "beta", "", "q,q"],
               "--set": FIX, "--overwrite": None,
               "--aircraft": ["seed", "AIRCRAFT-MISSING", "AIRCRAFT-BAD"]}
OUTS = ["FRESH.csv"] * 6 + ["FRESH.txt", "EXISTING.csv", "UNDER-A-FILE.csv"]
# Mostly nearly valid command lines (the required arguments present), so that most
# examples get past argparse and into the command.
MOSTLY = st.sampled_from([True] * 9 + [False])


@st.composite
def fit_lines(draw) -> list[str]:
    records = draw(st.lists(st.sampled_from(RECORD_KINDS), min_size=1, max_size=2)) \
        if draw(MOSTLY) else []
    model = ["--model", draw(st.sampled_from(MODELS[:5] * 2 + MODELS[5:]))] if draw(MOSTLY) \
        else []
    return records + model + draw(_options(FIT_OPTIONS))


@st.composite
def simulate_lines(draw) -> list[str]:
    out = ["--out", draw(st.sampled_from(OUTS))] if draw(MOSTLY) else []
    return out + draw(_options(SIM_OPTIONS))


@pytest.fixture(scope="module")
def fuzz_files(bench):
    b = bench
    files = {
        "good": b.rec, "missing": b.dir / "fuzz_missing.csv",
        "empty": b.record("fuzz_empty", text=""),
        "nan-ends": b.record("fuzz_nan", b.rows(lambda i, c: _cell(i, c, 0, 2, "nan"))),
        "degrees": _degrees(b),
        "short": b.record("fuzz_short", b.lines[:61]),
        "no-az": b.record("fuzz_no_az", [",".join(x.split(",")[:4])
                                      for x in b.lines]),
        "sidecar": b.rec.with_suffix(".toml"),
        "AIRCRAFT-MISSING": b.dir / "fuzz_plane_missing.toml",
        "AIRCRAFT-BAD": _aircraft_file(b, "fuzz_plane_bad", "mass = 941.1980645786279",
                                       "mass = -1.0"),
        "EXISTING.csv": b.record("fuzz_existing"),
        "UNDER-A-FILE.csv": b.rec / "rec.csv",
    }
    return files


def _resolve(tokens: list[str], files: dict, bench: Bench) -> list[str]:
    out = []
    for token in tokens:
        if token.startswith("FRESH"):
            out.append(str(bench.fresh(Path(token).suffix, stem="fuzz")))
        else:
            out.append(str(files.get(token, token)))
    return out


def _check_outcome(rc, err: str, command: str) -> None:
    from hypothesis import event

    event(f"exit status {rc}")
    assert "Traceback" not in err, err
    assert rc in (0, 2, EXIT_NOT_CONVERGED), f"exit status {rc}:\n{err}"
    errors = [line for line in err.splitlines() if line not in warning_lines(err)]
    if rc in (0, EXIT_NOT_CONVERGED):
        assert errors == [], err
    else:
        assert len(errors) == 1, f"expected one error line, got:\n{err}"
        assert errors[0].startswith((f"downwash {command}: error: ", "downwash: error: ")), err


FUZZ = settings(max_examples=100, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@FUZZ
@given(tokens=fit_lines())
def test_fit_command_lines_succeed_or_fail_in_one_line(bench, fuzz_files, capsys, tokens):
    rc, _, err = run(capsys, "fit", *_resolve(tokens, fuzz_files, bench))
    _check_outcome(rc, err, "fit")


@FUZZ
@given(tokens=simulate_lines())
def test_simulate_command_lines_succeed_or_fail_in_one_line(bench, fuzz_files, capsys, tokens):
    rc, _, err = run(capsys, "simulate", *_resolve(tokens, fuzz_files, bench))
    _check_outcome(rc, err, "simulate")
    assert fuzz_files["good"].is_file() and fuzz_files["AIRCRAFT-BAD"].is_file()



def test_closed_pipe_stops_quietly():
    """``downwash effects | head -0``: no traceback when the reader goes away."""
    proc = subprocess.Popen([sys.executable, "-m", "downwash.cli", "effects"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # before the child has written anything
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 141, err
    assert err == ""


def test_library_messages_gain_their_flags_on_the_command_line():
    import doctest

    from downwash.cli import common
    from downwash.simulation import parse_noise

    assert doctest.testmod(common).failed == 0
    with pytest.raises(SettingsError) as info:
        parse_noise("q=x")
    assert "--" not in str(info.value)  # the library names its parameter, not a flag
    assert common.with_flags(str(info.value)).startswith("--noise 'q=x': ")
    assert common.with_flags("a.csv: bad cell") == "a.csv: bad cell"


RENAMED = [  # command, required arguments, old spelling, new spelling, value (None: a switch)
    ("design", ["--prior", "p.toml"], "--amplitude", "--amplitude-deg", "3"),
    ("design", ["--prior", "p.toml"], "--draws", "--prior-draws", "7"),
    ("design", ["--prior", "p.toml"], "--force", "--overwrite", None),
    ("simulate", ["--out", "r.csv"], "--amplitude", "--amplitude-deg", "3"),
    ("diagnose", ["r.csv"], "--max-steps", "--max-effects", "2"),
    ("sensitivity", ["r.csv", "--out", "s"], "--priors", "--prior", "a.toml"),
    ("prior", [], "--force", "--overwrite", None),
    ("demo", [], "--force", "--overwrite", None),
]


@pytest.mark.parametrize(("command", "required", "old", "new", "value"), RENAMED,
                         ids=[f"{c}{o}" for c, _, o, _, _ in RENAMED])
def test_an_earlier_spelling_does_what_the_new_one_does_and_says_so(command, required, old,
                                                                    new, value, capsys):
    parser = build_parser()
    tail = [] if value is None else [value]
    with_new = parser.parse_args([command, *required, new, *tail])
    assert capsys.readouterr().err == ""
    with_old = parser.parse_args([command, *required, old, *tail])
    err = capsys.readouterr().err.strip().splitlines()
    assert vars(with_old) == vars(with_new)
    assert len(err) == 1 and old in err[0] and f"use {new}" in err[0], err
    help_text = subparsers()[command].format_help()
    assert not re.search(re.escape(old) + r"(?![\w-])", help_text), "the old spelling is shown"


def test_the_earlier_spelling_of_repeated_priors_still_takes_several():
    args = build_parser().parse_args(["sensitivity", "r.csv", "--out", "s", "--prior", "a.toml",
                                      "--priors", "b.toml", "c.toml"])
    assert args.priors == ["a.toml", "b.toml", "c.toml"]
