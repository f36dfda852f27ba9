"""Simulated flight records, exact through the frequency response.

:func:`simulate` makes a :class:`~downwash.records.Record` of a model: the
elevator input, the exact response (:mod:`downwash.simulation.response`),
sensor noise and what a flight and its data system add: a Dryden vertical
gust (process noise, :mod:`downwash.simulation.turbulence`, its response the
plant's), noise on the measured elevator (errors in the input), the input held
from sample to sample (:func:`~downwash.simulation.response.zoh_frequency_response`)
and recording skews between channels, each exact in the frequency domain.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from downwash.aircraft import Aircraft, SensorPositions
from downwash.errors import SettingsError
from downwash.models import ShortPeriodModel
from downwash.records.datasystem import DELAY_CHANNELS, DataSystem
from downwash.records.inputs import make_input
from downwash.records.record import Record, truth_from_notes, truth_note
from downwash.simulation.dynamic_pressure import add_dynamic_pressure, short_period_terms
from downwash.simulation.response import _fft_length, response_time_history
from downwash.simulation.settings import (
    DEFAULT_ALTITUDE,
    REALISTIC_SPEED_NOISE,
    TURBULENCE_LEAD_IN,
    parse_noise,
    parse_skew,
)
from downwash.simulation.turbulence import DrydenGust, dryden_vertical

# truth_from_notes is re-exported: the notes format is Record's (records.record), and
# tests check through this name that diagnose never reads a truth from the notes

__all__ = ["DECLARE", "declared", "simulate", "truth_from_notes"]


def simulate(model: ShortPeriodModel, theta: np.ndarray | Mapping[str, float], *,
             input: str | np.ndarray = "doublet", amplitude_rad: float | None = None,
             duration: float = 20.0, dt: float = 0.02,
             noise: str | Mapping[str, float] | None = "realistic",
             seed: int | np.random.Generator | None = 0, name: str = "simulated",
             input_options: Mapping[str, Any] | None = None,
             turbulence: str | None = None, altitude: float = DEFAULT_ALTITUDE,
             input_hold: bool = False, skew: str | Mapping[str, float] | None = None,
             declare: str = "exact", dynamic_pressure: bool = False) -> Record:
    """Simulate a flight record of a model.

    Parameters
    ----------
    model : ShortPeriodModel
        The model that generates the data (its outputs are recorded).
    theta : ndarray or mapping
        True parameters (full vector or ``name -> value``).
    input : {"doublet", "3211", "multisine"} or ndarray
        The elevator input, or explicit samples [rad].
    amplitude_rad : float, optional
        Amplitude of a named input shape [rad] (default 2 deg). Refused with
        explicit samples, which are the input as they are.
    duration, dt : float
        Record length and sample interval [s].
    noise : str or mapping
        Measurement noise standard deviations of the outputs and the measured
        elevator (see :func:`parse_noise`).
    seed : int or Generator
        Seed of the noise and the turbulence.
    name : str
        Record name.
    input_options : mapping, optional
        Passed to :func:`downwash.records.inputs.make_input`.
    turbulence : {"light", "moderate", "severe"}, optional
        A Dryden vertical gust (:mod:`downwash.simulation.turbulence`) at the
        record's airspeed and ``altitude``: process noise, entering the
        aerodynamics as the angle of attack w_g/U.
    altitude : float
        Altitude above ground [m] of the turbulence model.
    input_hold : bool
        The aircraft sees each elevator sample held until the next
        (:func:`zoh_frequency_response`); the record holds the samples.
    skew : str or mapping, optional
        Recording skews per channel [s] (:func:`parse_skew`): a channel recorded
        late (positive) or early; the elevator's too (the aircraft still sees
        the true input at the true time).
    declare : {"exact", "hold", "nothing"}
        What the record says about its data system (:data:`DECLARE`):
        ``"exact"`` (default) the truth: the input's hold (``zoh`` or
        ``linear``), the sample rate and every channel's delay (the skews) with
        tolerance 0 in its :class:`~downwash.records.DataSystem`, and the
        sensor positions (the ``vane_offset`` and ``accelerometer_offset`` it
        simulates, else the CG) with tolerance 0 in its aircraft's
        :class:`~downwash.aircraft.SensorPositions`; ``"hold"`` the hold, the
        rate and the sensors only (the timing left to the nuisances, as a
        record whose data system documents only how its input was made);
        ``"nothing"`` nothing (a record of unknown provenance).
    dynamic_pressure : bool
        Fly the dynamic pressure's change where airspeed is an output
        (:mod:`downwash.simulation.dynamic_pressure`; default: constant).

    Returns
    -------
    downwash.records.Record
        With the aircraft and flight condition, ``truth`` the true values;
        ``notes`` state them, the input, noise, turbulence, hold and skews.

    Notes
    -----
    Random draws, in order: the output noise (alpha, q, az, as before the
    elevator noise and turbulence were added, so a record of a seed keeps its
    sensor noise), the elevator noise, then the gust.
    """
    n, time = _time_grid(duration, dt)
    theta = _theta_vector(model, theta)
    u, input_name = _elevator(input, time, amplitude_rad, input_options)
    sd = _noise_sd(noise)
    skews = parse_skew(skew)
    gust_model = (None if turbulence is None
                  else dryden_vertical(turbulence, altitude, model.flight.airspeed))
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    draws = {out: rng.standard_normal(n) for out in model.outputs}
    elevator_noise = rng.standard_normal(n) if sd["elevator"] > 0 else np.zeros(n)
    y = _true_outputs(model, theta, u, dt, gust_model, rng, hold=input_hold,
                      skew=_output_skews(skews, model.outputs))
    y = _with_dynamic_pressure(model, theta, time, u, y) if dynamic_pressure else y
    channels = {"elevator": _recorded_elevator(u, dt, skews.get("elevator", 0.0), input_hold)
                + sd["elevator"] * elevator_noise}
    for i, out in enumerate(model.outputs):
        channels[out] = y[i] + sd[out] * draws[out]
    truth = {p: float(v) for p, v in zip(model.parameter_names, theta, strict=True)}
    data_system, aircraft = declared(model, truth, dt, input_hold, skews, declare)
    notes = (truth_note(model.name, truth),
             _input_note(input_name, u, amplitude_rad),
             "noise sd " + ", ".join(f"{o}={sd[o]:.3g}" for o in model.outputs),
             f"seed {seed if not isinstance(seed, np.random.Generator) else 'generator'}",
             *_system_notes(sd, gust_model, input_hold, skews))
    return Record(time=time, channels=channels, aircraft=aircraft, flight=model.flight,
                  name=name, source="", sha256="", notes=notes, truth=truth,
                  data_system=data_system)


def _with_dynamic_pressure(model: ShortPeriodModel, theta: np.ndarray, time: np.ndarray,
                           u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The outputs with the dynamic pressure's change over the maneuver flown (first order).

    The products of the true terms with the noise-free states
    (:func:`~downwash.simulation.dynamic_pressure.add_dynamic_pressure`), which
    ``--dynamic-pressure auto`` conditions out of a record again; the outputs
    as they are where airspeed is not one.
    """
    if "airspeed" not in model.outputs:
        return y
    clean = Record(time=time, channels={"elevator": u, **dict(zip(model.outputs, y, strict=True))},
                   aircraft=model.aircraft, flight=model.flight, name="noise-free")
    flown = add_dynamic_pressure(clean, short_period_terms(model, theta))
    return np.array([flown.channels[o] for o in model.outputs])


def _time_grid(duration: float, dt: float) -> tuple[int, np.ndarray]:
    """The number of samples and the sample times [s] of a record; refuses a bad grid."""
    if dt <= 0 or duration <= 4 * dt:
        raise SettingsError(f"simulate: need dt > 0 and duration > 4 dt (got dt={dt}, "
                            f"duration={duration})")
    n = int(round(duration / dt)) + 1
    return n, np.arange(n) * dt


def _noise_sd(noise: str | Mapping[str, float] | None) -> dict[str, float]:
    """The noise sds of :func:`parse_noise`, with the four-state model's airspeed and theta."""
    sd = parse_noise(noise)
    preset = isinstance(noise, str) and noise.startswith("realistic")
    for out in REALISTIC_SPEED_NOISE:
        sd.setdefault(out, REALISTIC_SPEED_NOISE[out] if preset else 0.0)
    return sd


def _output_skews(skews: Mapping[str, float], outputs: tuple[str, ...]) -> dict[str, float]:
    """The skews of the recorded outputs; a skew of a channel the record lacks is refused."""
    unknown = [k for k in skews if k != "elevator" and k not in outputs]
    if unknown:
        raise SettingsError(f"skew {unknown[0]}: the record has no {unknown[0]!r} channel "
                            f"(outputs {', '.join(outputs)})")
    return {k: v for k, v in skews.items() if k in outputs}


DECLARE = ("exact", "hold", "nothing")
"""What a simulated record declares of its data system (:func:`simulate`'s ``declare``)."""


def declared(model: ShortPeriodModel, truth: Mapping[str, float], dt: float, hold: bool,
             skews: Mapping[str, float], declare: str) -> tuple[DataSystem, Aircraft]:
    """The data system and the aircraft (with its sensors) a simulated record declares.

    Raises
    ------
    SettingsError
        For a ``declare`` not in :data:`DECLARE`.
    """
    if declare not in DECLARE:
        raise SettingsError(f"declare {declare!r}: use one of {', '.join(DECLARE)}")
    if declare == "nothing":
        return DataSystem(), model.aircraft
    channels = ("elevator", *(o for o in model.outputs if o in DELAY_CHANNELS))
    timing = {}
    if declare == "exact":
        timing = {"delay_s": {c: float(skews.get(c, 0.0)) for c in channels},
                  "delay_tolerance_s": dict.fromkeys(channels, 0.0)}
    system = DataSystem(input_hold="zoh" if hold else "linear", sample_rate_hz=1.0 / dt,
                        **timing)
    sensors = SensorPositions(vane_x=float(truth.get("vane_offset", 0.0)), vane_x_tolerance=0.0,
                              accelerometer_x=float(truth.get("accelerometer_offset", 0.0)),
                              accelerometer_x_tolerance=0.0)
    return system, dataclasses.replace(model.aircraft, sensors=sensors)


def _true_outputs(model: ShortPeriodModel, theta: np.ndarray, u: np.ndarray, dt: float,
                  gust_model: DrydenGust | None, rng: np.random.Generator, *, hold: bool,
                  skew: Mapping[str, float]) -> np.ndarray:
    """The outputs without sensor noise, ``(n_outputs, N)``.

    The elevator's response, and the gust's in stationary turbulence (the
    aircraft has flown through it for :data:`TURBULENCE_LEAD_IN`; the gust's
    samples are the last draws from ``rng``).
    """
    if gust_model is None:
        return response_time_history(model, theta, u, dt, hold=hold, skew=skew)
    lead = int(np.ceil(TURBULENCE_LEAD_IN / dt))
    gust = gust_model.samples(lead + u.size, dt, rng) / model.flight.airspeed
    return response_time_history(model, theta, np.concatenate([np.zeros(lead), u]), dt,
                                 hold=hold, skew=skew, gust=gust)[:, lead:]


def _theta_vector(model: ShortPeriodModel, theta: np.ndarray | Mapping[str, float]
                  ) -> np.ndarray:
    """The full parameter vector from a vector or a ``name -> value`` mapping."""
    if isinstance(theta, Mapping):
        missing = [p for p in model.parameter_names if p not in theta]
        if missing:
            raise SettingsError(f"simulate: missing true value(s) for {missing}")
        theta = np.array([float(theta[p]) for p in model.parameter_names])
    return np.asarray(theta, dtype=float)


DEFAULT_AMPLITUDE_RAD = float(np.deg2rad(2.0))
"""Amplitude of a named input shape when none is given [rad] (2 deg)."""


def _input_note(input_name: str, u: np.ndarray, amplitude_rad: float | None) -> str:
    """The record's note on its input: the shape and the amplitude it was made with.

    Given samples have no amplitude setting: the note gives their peak instead.
    """
    if input_name == "user":
        peak = float(np.rad2deg(np.max(np.abs(u)))) if u.size else 0.0
        return f"input user (given samples), peak |elevator| {peak:.3g} deg"
    amplitude = DEFAULT_AMPLITUDE_RAD if amplitude_rad is None else amplitude_rad
    return f"input {input_name}, amplitude {np.rad2deg(amplitude):.3g} deg"


def _elevator(input: str | np.ndarray, time: np.ndarray, amplitude_rad: float | None,
              input_options: Mapping[str, Any] | None) -> tuple[np.ndarray, str]:
    """The true elevator samples [rad] and the input's name for the notes."""
    if isinstance(input, str):
        amplitude = DEFAULT_AMPLITUDE_RAD if amplitude_rad is None else amplitude_rad
        return make_input(input, time, amplitude, **dict(input_options or {})), input
    if amplitude_rad is not None:
        raise SettingsError("simulate: amplitude_rad is for a named input shape; explicit "
                            "input samples are the input as they are (scale them instead)")
    u = np.asarray(input, dtype=float)
    if u.shape != time.shape:
        raise SettingsError(f"simulate: input has {u.size} samples, expected {time.size}")
    return u, "user"


def _recorded_elevator(u: np.ndarray, dt: float, tau: float, hold: bool) -> np.ndarray:
    """The true elevator as recorded ``tau`` late: its value at ``t - tau``.

    Held input: the staircase at ``t - tau`` (trim, zero, before the first sample
    and after the last one's interval). Otherwise the band-limited signal through
    the samples (zero-padded), shifted by the phase ``exp(-j omega tau)``.
    """
    if tau == 0:
        return u.copy()
    n = u.size
    if hold:
        k = np.floor((np.arange(n) * dt - tau) / dt + 1e-9).astype(np.int64)
        inside = (k >= 0) & (k < n)
        return np.where(inside, u[np.clip(k, 0, n - 1)], 0.0)
    m = _fft_length(n, dt, None)
    omega = 2 * np.pi * np.fft.rfftfreq(m, dt)
    return np.fft.irfft(np.fft.rfft(u, m) * np.exp(-1j * omega * tau), m)[:n]


def _system_notes(sd: Mapping[str, float], gust: DrydenGust | None, hold: bool,
                  skews: Mapping[str, float]) -> tuple[str, ...]:
    """Notes on the elevator noise, the turbulence, the input hold and the skews."""
    notes = []
    if sd["elevator"] > 0:
        notes.append(f"elevator noise sd {sd['elevator']:.3g} rad (the aircraft is driven by "
                     "the true elevator)")
    if gust is not None:
        notes.append(f"turbulence {gust.level}: Dryden vertical gust (MIL-F-8785C), altitude "
                     f"{gust.altitude:.6g} m, sigma_w {gust.sigma:.4g} m/s, L_w {gust.scale:.4g}"
                     f" m, airspeed {gust.airspeed:.6g} m/s")
    if hold:
        notes.append("input hold: the aircraft sees each elevator sample held until the next")
    if skews:
        notes.append("skew " + ", ".join(f"{k}={v:.6g} s" for k, v in skews.items())
                     + " (positive: recorded late)")
    return tuple(notes)
