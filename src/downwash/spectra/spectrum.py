"""Measured spectra: a flight record taken to the frequency domain.

A :class:`Spectrum` holds the finite Fourier transforms of one maneuver's
input and outputs on a band of (by default independent) frequencies, with the
time-domain facts the likelihood needs: record length, sample interval and the
boundary values of the states.

Conditioning done by :func:`record_spectrum` (and said in ``notes``):

* trim removal: each channel has its value at the start subtracted (the mean
  of the first ``trim_samples`` samples), so the maneuver starts from zero;
* end terms: a maneuver that does not end at trim leaves a term
  ``x(T) exp(-j w T) - x(0)`` in the transform of the state equations. It is
  not removed from the data; the likelihood estimates it (two real nuisance
  numbers per maneuver, for alpha and q, profiled out in closed form), which
  is exact for the quasi-steady model and a close approximation for models
  with aerodynamic memory;
* frequencies: multiples of 1/T inside the band, so neighbouring Fourier
  coefficients of white noise are uncorrelated;
* the input's reconstruction: a held input (zero-order hold, declared in the
  record's data system or detected as a staircase,
  :func:`downwash.records.datasystem.resolve_input_hold`) is transformed
  exactly as the staircase the aircraft saw
  (:func:`~downwash.spectra.fourier.held_fourier_transform`); an interpolated
  one, and every output, with the cubic rule
  (:func:`~downwash.spectra.fourier.finite_fourier_transform`). Treating a
  held input as interpolated advances it by half a sample.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from downwash.errors import SettingsError
from downwash.records.datasystem import resolve_input_hold
from downwash.records.record import OUTPUTS
from downwash.spectra.fourier import (
    finite_fourier_transform,
    held_feedthrough_factor,
    held_fourier_transform,
    independent_frequencies,
)

__all__ = ["TRIM_SAMPLES", "Spectrum", "frequency_response_spectrum", "record_spectrum",
           "suggest_band", "trim_count"]

TRIM_SAMPLES = 5
"""Initial samples averaged for each channel's trim (:func:`record_spectrum`'s default)."""


def trim_count(n_samples: int, trim_samples: int = TRIM_SAMPLES) -> int:
    """The samples a record of ``n_samples`` averages for its trim: at most a tenth of it."""
    return max(1, min(trim_samples, n_samples // 10))


@dataclass(frozen=True)
class Spectrum:
    """Fourier coefficients of one maneuver on a frequency band.

    Parameters
    ----------
    omega : ndarray
        Angular frequencies [rad/s], shape ``(n_freq,)``.
    inputs : ndarray
        Input (elevator) transform [rad s], shape ``(1, n_freq)``.
    outputs : ndarray
        Output transforms, shape ``(n_outputs, n_freq)`` [unit of output x s].
    output_names : tuple of str
        Names of the output rows (subset of alpha, q, az in that order).
    duration : float
        Record length T [s]; ``inf`` for frequency-response data.
    end_terms : bool
        Whether the likelihood should estimate the end terms of this maneuver.
    name, source, sha256 : str
        Provenance of the record.
    notes : tuple of str
        What the conditioning did.
    input_hold : {"linear", "zoh"}
        How the input was transformed: interpolated between samples or held
        (zero-order hold); ``"linear"`` for frequency-response data.
    """

    omega: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray
    output_names: tuple[str, ...]
    duration: float = float("inf")
    dt: float | None = None
    end_terms: bool = False
    name: str = "spectrum"
    source: str = ""
    sha256: str = ""
    notes: tuple[str, ...] = ()
    trim: dict[str, float] = field(default_factory=dict)
    input_hold: str = "linear"

    def __post_init__(self) -> None:
        if self.inputs.shape != (1, self.omega.size):
            raise SettingsError(f"{self.name}: inputs must have shape (1, {self.omega.size})")
        if self.outputs.shape != (len(self.output_names), self.omega.size):
            raise SettingsError(f"{self.name}: outputs must have shape "
                                f"({len(self.output_names)}, {self.omega.size})")

    @property
    def n_freq(self) -> int:
        """Number of frequencies."""
        return self.omega.size

    @property
    def band(self) -> tuple[float, float]:
        """Lowest and highest frequency [rad/s]."""
        return float(self.omega[0]), float(self.omega[-1])

    @property
    def feedthrough(self) -> np.ndarray | None:
        """A held input's az feedthrough factor at :attr:`omega`, or None for an interpolated one.

        :func:`~downwash.spectra.fourier.held_feedthrough_factor`: the model's
        plant adds the staircase term of a held input that the measured az
        carries (:class:`~downwash.models.plant.Plant`).
        """
        if self.input_hold != "zoh" or self.dt is None:
            return None
        return held_feedthrough_factor(self.dt, self.omega)

    def select_outputs(self, names: Sequence[str]) -> Spectrum:
        """The same spectrum with only some outputs."""
        idx = []
        for n in names:
            if n not in self.output_names:
                raise SettingsError(f"{self.name}: output {n!r} is not measured "
                                    f"(have {', '.join(self.output_names)})")
            idx.append(self.output_names.index(n))
        return replace(self, outputs=self.outputs[idx], output_names=tuple(names))


def frequency_response_spectrum(omega: np.ndarray, response: np.ndarray,
                                output_names: Sequence[str], *, name: str = "frequency-response"
                                ) -> Spectrum:
    """Wrap frequency-response data (unit input at every frequency) as a spectrum.

    This is how the paper's computer data are analysed: the "measurement" is
    H(j omega) itself, with no end terms.

    Parameters
    ----------
    omega : ndarray
        Angular frequencies [rad/s].
    response : ndarray
        Complex, shape ``(n_outputs, n_freq)`` or ``(n_outputs, 1, n_freq)``.
    output_names : sequence of str
        Names of the rows.
    """
    omega = np.asarray(omega, dtype=float)
    response = np.asarray(response, dtype=complex)
    if response.ndim == 3:
        response = response[:, 0, :]
    return Spectrum(omega=omega, inputs=np.ones((1, omega.size), dtype=complex),
                    outputs=response, output_names=tuple(output_names), name=name,
                    notes=("frequency-response data: unit input, no end terms",))


def record_spectrum(record, band_rad_s: tuple[float, float] | None = None, *,
                    outputs: Sequence[str] | None = None, omega: np.ndarray | None = None,
                    trim_samples: int = TRIM_SAMPLES, end_terms: bool = True) -> Spectrum:
    """Fourier-transform a flight record on a band of independent frequencies.

    Parameters
    ----------
    record : downwash.records.Record
        The maneuver (SI units).
    band_rad_s : (float, float), optional
        Band [rad/s]; default :func:`suggest_band`.
    outputs : sequence of str, optional
        Outputs to use (default: all of alpha, q, az that are measured).
    omega : ndarray, optional
        Explicit evenly spaced frequencies [rad/s] instead of the independent ones.
    trim_samples : int
        Number of initial samples averaged to estimate trim.
    end_terms : bool
        Estimate the end terms in the likelihood (recommended).

    Raises
    ------
    SettingsError
        If the band is outside what the record supports (below 1/T, above
        Nyquist), or there is no input power in it.
    """
    t = np.asarray(record.time, dtype=float)
    dt = float(np.mean(np.diff(t)))
    duration = float(t[-1] - t[0])
    where = getattr(record, "source", "") or record.name  # the file, when there is one
    names = _output_names(record, outputs, where)
    lo, hi = _checked_band(record, band_rad_s, dt, duration, where)
    if omega is None:
        omega = independent_frequencies(duration, (lo, hi))
    omega = np.asarray(omega, dtype=float)
    if omega.size < 3:
        raise SettingsError(f"{where}: band {lo:g}..{hi:g} rad/s holds only {omega.size} "
                            f"independent frequencies of this {duration:.3g} s record; "
                            "widen the band or use a longer record")
    n0 = trim_count(t.size, trim_samples)
    hold = resolve_input_hold(record.data_system, record.channels["elevator"])
    spec, trim = _transformed(record, ("elevator", *names), n0, dt, omega, where,
                              held=hold.hold == "zoh")
    u = spec[:1]
    power = np.abs(u[0]) ** 2
    if not np.any(power > 1e-12 * max(float(np.max(power)), 1e-300)) or np.max(power) == 0:
        raise SettingsError(f"{where}: no elevator power in the band {lo:g}..{hi:g} rad/s "
                            "(the elevator input does not excite these frequencies)")
    notes = (f"trim removed: mean of the first {n0} samples of each channel",
             f"{omega.size} frequencies {omega[0]:.4g}..{omega[-1]:.4g} rad/s "
             f"(spacing {np.mean(np.diff(omega)):.4g} rad/s; 2 pi/T = "
             f"{2 * np.pi / duration:.4g})",
             "end terms estimated in the likelihood" if end_terms else "end terms ignored",
             hold.reason)
    return Spectrum(omega=omega, inputs=u, outputs=spec[1:], output_names=names,
                    duration=duration, dt=dt, end_terms=end_terms, name=record.name,
                    source=record.source, sha256=record.sha256,
                    notes=tuple(record.notes) + notes, trim=trim, input_hold=hold.hold)


def _output_names(record, outputs: Sequence[str] | None, where: str) -> tuple[str, ...]:
    """The outputs to use, in the order alpha, q, az; each must be measured."""
    names = tuple(o for o in OUTPUTS if o in record.channels)
    if outputs is not None:
        # airspeed and theta only when asked for (the speed-attitude model's outputs)
        known = tuple(o for o in (*names, "airspeed", "theta")
                      if o in record.channels and (o in names or o in outputs))
        missing = [o for o in outputs if o not in known]
        if missing:
            raise SettingsError(f"{where}: output(s) {missing} not measured "
                                f"(have {', '.join(known)})")
        names = tuple(o for o in known if o in outputs)
    if not names:
        raise SettingsError(f"{where}: no output channel (alpha, q or az) measured")
    return names


def _checked_band(record, band_rad_s: tuple[float, float] | None, dt: float, duration: float,
                  where: str) -> tuple[float, float]:
    """The band [rad/s] (suggested where not given), inside what the record resolves."""
    if band_rad_s is None:
        band_rad_s = suggest_band(record)
        lo, hi = (float(b) for b in band_rad_s)
        if not lo < hi:
            raise SettingsError(
                f"{where}: a {duration:.3g} s record is too short for a short-period "
                f"analysis: its lowest usable frequency 2 x 2 pi/T = {lo:.3g} rad/s is not "
                f"below the {hi:.3g} rad/s the default band may reach; use a record longer "
                f"than {4 * np.pi / hi:.3g} s or give --band")
    lo, hi = (float(b) for b in band_rad_s)
    nyquist = np.pi / dt
    if not (0 < lo < hi):
        raise SettingsError(f"band {lo:g}..{hi:g} rad/s: need 0 < low < high")
    if hi > nyquist:
        raise SettingsError(f"{where}: band {lo:g}..{hi:g} rad/s: above the Nyquist frequency "
                            f"{nyquist:.3g} rad/s (dt = {dt:.4g} s)")
    if lo < 2 * np.pi / duration * 0.999:
        raise SettingsError(f"{where}: band {lo:g}..{hi:g} rad/s: starts below 2 pi/T = "
                            f"{2 * np.pi / duration:.3g} rad/s, the lowest frequency a "
                            f"{duration:.3g} s record resolves")
    return lo, hi


def _transformed(record, channels: Sequence[str], n0: int, dt: float, omega: np.ndarray,
                 where: str, *, held: bool = False) -> tuple[np.ndarray, dict[str, float]]:
    """Finite Fourier transforms of the channels with trim removed, and the trims.

    With ``held`` the first channel (the input) is transformed as a staircase.
    """
    trim = {}
    rows = []
    for ch in channels:
        x = np.asarray(record.channels[ch], dtype=float)
        trim[ch] = float(np.mean(x[:n0]))
        rows.append(x - trim[ch])
    spec = finite_fourier_transform(np.vstack(rows), dt, omega, axis=-1)
    if held:
        spec[0] = held_fourier_transform(rows[0], dt, omega)
    if not np.all(np.isfinite(spec)):
        row = int(np.flatnonzero(~np.all(np.isfinite(spec), axis=1))[0])
        channel = channels[row]
        raise SettingsError(f"{where}: the Fourier transform of {channel} overflows (max "
                            f"|{channel}| = {np.max(np.abs(rows[row])):.3g} in SI units)")
    return spec, trim


def suggest_band(record, *, fraction: float = 0.02, max_rad_s: float = 12.0
                 ) -> tuple[float, float]:
    """Suggest an analysis band from the input's spectrum.

    The band runs from the lowest resolvable frequency (at least 2 x 2 pi/T)
    to the highest frequency at which the elevator's power spectrum is still
    above ``fraction`` of its peak, capped at ``max_rad_s`` (short-period
    dynamics rarely need more) and at half the Nyquist frequency.

    Parameters
    ----------
    record : downwash.records.Record
        The maneuver.
    fraction : float
        Power fraction of the peak that still counts as excitation.
    max_rad_s : float
        Upper cap [rad/s].
    """
    t = np.asarray(record.time, dtype=float)
    dt = float(np.mean(np.diff(t)))
    duration = float(t[-1] - t[0])
    w0 = 2 * np.pi / duration
    grid = np.arange(1, int(min(max_rad_s * 2, np.pi / dt) / w0) + 1) * w0
    u = np.asarray(record.channels["elevator"], dtype=float)
    u = u - u[0]
    power = np.abs(finite_fourier_transform(u, dt, grid)) ** 2
    above = np.nonzero(power >= fraction * power.max())[0]
    lo = max(2 * w0, 0.1)
    hi = float(grid[above[-1]]) if above.size else max_rad_s
    hi = min(max(hi, 4 * lo), max_rad_s, 0.5 * np.pi / dt)
    return lo, hi
