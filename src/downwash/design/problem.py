"""What is designed for: the model, the design prior's draws, the targets, record, noise, limits."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from downwash.aircraft import DEFAULT_LIMITS, LIMIT_KEYS, FlightLimits
from downwash.design.envelope import (
    DEFAULT_ENVELOPE,
    Envelope,
    PilotEstimate,
    design_draws,
)
from downwash.errors import SettingsError
from downwash.models import ShortPeriodModel
from downwash.priors import PriorSet
from downwash.simulation import REALISTIC_SPEED_NOISE, parse_noise

__all__ = ["DEFAULT_TARGETS", "LEAD_IN", "MAX_DESIGN_RAD_S", "MIN_ACTIVE", "MIN_TAIL", "RIDGE",
           "DesignProblem", "make_problem", "ridge_pairs"]

DEFAULT_TARGETS = ("Cm_q", "downwash_product")
"""Targets when none are named (those the model estimates)."""


RIDGE = ("Cm_alpha", "Cm_q", "downwash_product")
"""The nearly collinear parameters of the paper's finding."""


MAX_DESIGN_RAD_S = 12.0
"""Highest design frequency [rad/s] (``record_spectrum``'s default band stops there)."""


LEAD_IN = 1.0
"""Trim before a multistep's first pulse [s], as the built-in 3-2-1-1 and doublet."""


MIN_TAIL = 2.0
"""Least time [s] at trim after a designed input ends.

The likelihood's end terms are the two short-period states; an input still
active at the end of the record leaves the unsteady models' aerodynamic memory
unsettled there, which they do not represent, and biases the fit (noise-free
fits of a multisine run to the end were 4 sd off in Cm_q). The tail lets the
response settle first: :data:`MIN_TAIL`, or longer, the median over the
prior draws (:data:`TAIL_QUANTILE`) of the 2 % settling time of the
quasi-steady short period's slower pole, at most :data:`MAX_TAIL_FRACTION` of
the record. (At the slow edge of the seed prior a designed multisine still
gives biased fits with tails of 2-5 s: benchmarks/RESULTS.md, input design.)"""


MIN_ACTIVE = 2.0
"""Least time [s] a designed input may be active (the record less its tail); a 6 s record
with a 2 s tail leaves 4 s, as SIDPAC's 6-8 s maneuvers do."""


TAIL_QUANTILE = 50.0
"""Percentile of the prior draws' settling times the tail covers."""


MAX_TAIL_FRACTION = 0.25
"""Longest tail, as a fraction of the record."""


@dataclass(frozen=True)
class DesignProblem:
    """What is designed for: model, design prior's draws, targets, record, noise and limits.

    Attributes
    ----------
    model : ShortPeriodModel
        The model the records will be fitted with.
    prior : PriorSet
        The prior (its fixed parameters and ties hold in the fits; its
        precision is what the analysis adds to a flight's information).
    targets : tuple of str
        Free parameters whose posterior is to be narrow.
    duration, dt : float
        Record length and sample interval [s].
    amplitude_rad : float
        Largest elevator deflection [rad].
    noise_sd : dict
        Output name -> sensor noise standard deviation (SI units).
    draws : ndarray
        Draws of the design prior (plausible aircraft,
        :func:`~downwash.design.envelope.design_draws`), full parameter vectors
        ``(n_draws, n_params)``.
    tail : float
        Time at trim after the designed input ends [s] (:data:`MIN_TAIL`).
    nuisance_sd : dict
        Nuisance parameter -> the prior sd [its unit] the criterion marginalises
        it with (in place of the prior file's).
    limits : FlightLimits
        What the maneuver may do (the aircraft file's, defaults filled in).
    envelope : Envelope
        The bounds of a plausible aircraft the draws respect.
    notes : tuple of str
        One line for each setting that was filled in or changed.
    draw_info : dict
        ``plausible_prior_fraction`` and ``acceptance`` of the draws.
    max_frequency_rad_s : float
        Highest frequency the design counts information at and a multisine
        uses [rad/s] (:data:`MAX_DESIGN_RAD_S`): lower it to where the model is
        known to hold.
    """

    model: ShortPeriodModel
    prior: PriorSet
    targets: tuple[str, ...]
    duration: float
    dt: float
    amplitude_rad: float
    noise_sd: dict[str, float]
    draws: np.ndarray = field(repr=False)
    tail: float = MIN_TAIL
    nuisance_sd: dict[str, float] = field(default_factory=dict)
    limits: FlightLimits = DEFAULT_LIMITS
    envelope: Envelope = DEFAULT_ENVELOPE
    notes: tuple[str, ...] = ()
    draw_info: dict[str, float] = field(default_factory=dict)
    max_frequency_rad_s: float = MAX_DESIGN_RAD_S

    @property
    def time(self) -> np.ndarray:
        """Sample times of the record [s]."""
        return np.arange(int(round(self.duration / self.dt)) + 1) * self.dt

    @property
    def coefficient_variance(self) -> np.ndarray:
        """Variance of each output's Fourier coefficients, ``sd^2 dt^2 N``."""
        n = self.time.size
        return np.array([max(self.noise_sd[o], 1e-12) ** 2 * self.dt**2 * n
                         for o in self.model.outputs])

    @property
    def prior_precision(self) -> np.ndarray:
        """Inverse prior variances of the free parameters (the Laplace prior term).

        A nuisance parameter's is ``1 / nuisance_sd**2``.
        """
        return np.array([1.0 / self.nuisance_sd[n] ** 2 if n in self.nuisance_sd
                         else 1.0 / self.prior.distributions[n].variance
                         for n in self.prior.free])

    @property
    def target_index(self) -> np.ndarray:
        """Positions of the targets among the free parameters."""
        return np.array([self.prior.free.index(t) for t in self.targets])

    @property
    def nuisance_index(self) -> np.ndarray:
        """Positions of the nuisance parameters among the free parameters."""
        return np.array([self.prior.free.index(n) for n in self.nuisance_sd], dtype=int)

    @property
    def active(self) -> float:
        """Time the designed input may be active, from the start [s] (then the tail)."""
        return self.dt * int(round((self.time[-1] - self.tail) / self.dt))

    @property
    def top_rad_s(self) -> float:
        """The highest design frequency: the cap, or the Nyquist frequency's half if lower."""
        return min(self.max_frequency_rad_s, 0.5 * math.pi / self.dt)

    @property
    def omega(self) -> np.ndarray:
        """Design frequencies: harmonics ``2 pi k / T``, ``k >= 2``, up to the cap [rad/s]."""
        period = self.time[-1]
        top = self.top_rad_s
        k = np.arange(2, int(top * period / (2 * math.pi)) + 1)
        return 2 * math.pi * k / period

    def with_duration(self, duration: float) -> DesignProblem:
        """The same problem for another record length (the draws kept; the tail re-derived)."""
        check_duration(duration, self.dt)
        tail = _settling_tail(self.model, self.draws, float(duration))
        _check_active(duration, tail)
        return replace(self, duration=float(duration), tail=tail)


def check_duration(duration: float, dt: float) -> None:
    """Refuse a record length or sample interval that is not positive and finite."""
    if not (math.isfinite(duration) and duration > 0 and math.isfinite(dt) and dt > 0):
        raise SettingsError(f"design duration {duration:g} s, dt {dt:g} s: need positive, "
                            "finite values")


def _check_active(duration: float, tail: float) -> None:
    if duration - tail < MIN_ACTIVE:
        raise SettingsError(f"design duration {duration:g} s: the input needs at least "
                            f"{MIN_ACTIVE:g} s before the {tail:.3g} s the response takes to "
                            f"settle; give at least {MIN_ACTIVE + tail:.3g} s")


def make_problem(model: ShortPeriodModel, prior: PriorSet, *, duration: float,
                 amplitude_rad: float, targets: Sequence[str] | None = None, dt: float = 0.02,
                 noise: str | Mapping[str, float] | None = "realistic", n_draws: int = 48,
                 seed: int = 0, envelope: Envelope = DEFAULT_ENVELOPE,
                 estimate: PilotEstimate | None = None,
                 nuisance_sd: Mapping[str, float] | None = None,
                 limits: FlightLimits | None = None, notes: Sequence[str] = (),
                 max_frequency_rad_s: float = MAX_DESIGN_RAD_S) -> DesignProblem:
    """Check the settings and draw the aircraft the design is for.

    Parameters
    ----------
    model : ShortPeriodModel
        The model the flights will be fitted with.
    prior : PriorSet
        A prior for this model (:func:`downwash.priors.load_prior`).
    duration : float
        Record length [s].
    amplitude_rad : float
        Elevator amplitude limit [rad], positive, at most the elevator travel.
    targets : sequence of str, optional
        Free parameters to determine (default: those of :data:`DEFAULT_TARGETS`
        the prior leaves free).
    dt : float
        Sample interval [s].
    noise : str or mapping
        Sensor noise (:func:`downwash.simulation.parse_noise`); the ``realistic``
        presets give the four-state outputs their levels too.
    n_draws : int
        Draws of the design prior the design averages over.
    seed : int
        Seed of the draws.
    envelope : Envelope
        Bounds of a plausible aircraft (:mod:`downwash.design.envelope`).
    estimate : PilotEstimate, optional
        An earlier flight's estimate to design against (multiplied into the
        prior for the draws; the analysis precision stays the prior's).
    nuisance_sd : mapping, optional
        Free parameters that are nuisances -> their prior sd [unit of each]:
        marginalised in the criterion with that sd (the Schur complement of
        the information, :func:`~downwash.design.criterion.marginal_information`),
        drawn from ``Normal(prior mean, sd)``.
    limits : FlightLimits, optional
        What the maneuver may do (default the aircraft file's, each one it
        lacks from :data:`~downwash.aircraft.DEFAULT_LIMITS`).
    notes : sequence of str
        The caller's lines about the settings, kept first in :attr:`DesignProblem.notes`.
    max_frequency_rad_s : float
        Highest frequency the design counts and a multisine uses [rad/s]
        (:data:`MAX_DESIGN_RAD_S`): where the model is known to hold.

    Returns
    -------
    DesignProblem

    Raises
    ------
    SettingsError
        For a target or nuisance the prior does not leave free, an amplitude
        that is not positive or exceeds the elevator travel, a record too
        short for the input and its tail, or a prior with too few plausible
        aircraft.
    """
    if tuple(prior.names) != tuple(model.parameter_names):
        raise SettingsError(f"{prior.source}: covers {list(prior.names)}, model {model.name} "
                            f"has {list(model.parameter_names)}")
    if targets is None:
        targets = tuple(t for t in DEFAULT_TARGETS if t in prior.free)
    targets = tuple(targets)
    bad = [t for t in targets if t not in prior.free]
    if not targets or bad:
        raise SettingsError(f"design targets {list(bad) or 'none'}: a target must be a "
                            f"parameter the prior leaves free ({', '.join(prior.free)})")
    nuisance_sd = {k: float(v) for k, v in (nuisance_sd or {}).items()}
    _check_nuisances(nuisance_sd, prior, targets)
    limits, limit_notes = _limits(model, limits)
    notes = [*notes, *limit_notes]
    _check_amplitude(amplitude_rad, limits)
    check_duration(duration, dt)
    _check_max_frequency(max_frequency_rad_s)
    sd = parse_noise(noise)
    if isinstance(noise, str) and noise.startswith("realistic"):
        for out, value in REALISTIC_SPEED_NOISE.items():
            sd.setdefault(out, value)
    missing = [o for o in model.outputs if o not in sd]
    if missing:
        raise SettingsError(f"design noise: no level for output(s) {', '.join(missing)}")
    centre = {n: (prior.distributions[n].mean, s) for n, s in nuisance_sd.items()}
    draws, info = design_draws(model, prior, n_draws, seed=seed, envelope=envelope,
                               estimate=estimate, nuisance=centre)
    tail = _settling_tail(model, draws, float(duration))
    _check_active(duration, tail)
    problem = DesignProblem(model, prior, targets, float(duration), float(dt),
                            float(amplitude_rad), {o: sd[o] for o in model.outputs}, draws,
                            tail, nuisance_sd, limits, envelope, tuple(notes), info,
                            float(max_frequency_rad_s))
    if problem.omega.size < 2:
        raise SettingsError(f"design duration {duration:g} s: too short for two harmonics "
                            f"below {problem.top_rad_s:g} rad/s")
    return problem


def _check_max_frequency(max_frequency_rad_s: float) -> None:
    """Refuse a frequency cap that is not a positive number.

    The cap is where a user says the model holds: on JSBSim's Cessna 172P a
    designed multisine's Cm_q came out 3 spreads biased from its 6-12 rad/s
    content.
    """
    if not (math.isfinite(max_frequency_rad_s) and max_frequency_rad_s > 0):
        raise SettingsError(f"design max frequency {max_frequency_rad_s!r} rad/s: must be a "
                            "positive number")


def _check_nuisances(nuisance_sd: Mapping[str, float], prior: PriorSet,
                     targets: Sequence[str]) -> None:
    for name, value in nuisance_sd.items():
        if name not in prior.free:
            raise SettingsError(f"nuisance {name}: not a free parameter of the prior "
                                f"({', '.join(prior.free)}); add its effect to the model "
                                "and the prior")
        if name in targets:
            raise SettingsError(f"nuisance {name}: also a target")
        if not (math.isfinite(value) and value > 0):
            raise SettingsError(f"nuisance {name}: prior sd {value!r} must be positive")


def _limits(model: ShortPeriodModel, limits: FlightLimits | None
            ) -> tuple[FlightLimits, list[str]]:
    """The limits to design within, and a note naming any default that stands in."""
    given = limits if limits is not None else model.aircraft.limits
    given = given if given is not None else FlightLimits()
    missing = [k for k in LIMIT_KEYS if getattr(given, k) is None]
    notes = []
    if missing:
        notes.append(f"limits: {', '.join(missing)} not given for aircraft "
                     f"{model.aircraft.name!r}; the package defaults stand in "
                     "([aircraft.limits], downwash.aircraft.DEFAULT_LIMITS)")
    return given.merged(DEFAULT_LIMITS), notes


def _check_amplitude(amplitude_rad: float, limits: FlightLimits) -> None:
    if not (math.isfinite(amplitude_rad) and amplitude_rad > 0):
        raise SettingsError(f"design amplitude {amplitude_rad:g} rad: must be positive")
    if amplitude_rad > limits.elevator_travel * (1 + 1e-9):
        travel = math.degrees(limits.elevator_travel)
        raise SettingsError(f"design amplitude {math.degrees(amplitude_rad):.3g} deg: more "
                            f"than the elevator travel of {travel:.3g} deg ([aircraft.limits] "
                            "elevator_travel)")


def _settling_tail(model: ShortPeriodModel, draws: np.ndarray, duration: float) -> float:
    """The tail after the input [s]: settling time of most draws, within its bounds.

    The 2 % settling time ``4 / |Re s|`` of the slower pole of the quasi-steady
    short period (an over-damped one has a slow real pole).
    """
    terms = model.base_terms(draws)
    trace = terms["Za"] + terms["Mq"]
    det = terms["Za"] * terms["Mq"] - (1.0 + terms["Zq"]) * terms["Ma"]
    disc = trace**2 - 4.0 * det
    slow = np.where(disc < 0, 0.5 * trace, 0.5 * (trace + np.sqrt(np.abs(disc))))
    tail = float(np.percentile(4.0 / np.abs(slow), TAIL_QUANTILE))
    return float(np.clip(tail, MIN_TAIL, max(MIN_TAIL, MAX_TAIL_FRACTION * duration)))


def ridge_pairs(free: Sequence[str]) -> list[tuple[str, str]]:
    """The pairs of :data:`RIDGE` parameters among the free ones (their ``|r|`` is reported)."""
    ridge = [n for n in RIDGE if n in free]
    return [(a, b) for i, a in enumerate(ridge) for b in ridge[i + 1:]]
