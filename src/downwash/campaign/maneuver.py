"""One maneuver of a campaign: its spectrum, its own model and prior, its flight condition.

Every maneuver keeps what a single-maneuver posterior has: its own flight
condition (the model is built at the record's airspeed and density), its own
trim and end terms (its spectrum), its own noise model (chosen from its own
residual when sampled) and its own sampled noise levels or nuisance effects,
and its own data-system nuisances (:mod:`downwash.priors.nuisances`: the
timing and sensor positions ``downwash sample`` marginalises, with the same
builder and priors, from its own record's data system and kinematic check).
The data-system nuisances are never pooled: like the noise levels they are
each maneuver's own, integrated out of its stage-1 posterior, so maneuvers
whose data systems differ (one declares its timing exact) pool the same
derivatives.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from downwash.aircraft import Aircraft
from downwash.campaign.conditions import condition_values
from downwash.checks import CompatibilityReport, check_record
from downwash.errors import SettingsError
from downwash.models import ShortPeriodModel, build_model
from downwash.priors import PriorSet
from downwash.priors.files import read_prior_file
from downwash.priors.nuisances import (
    NUISANCE_MODES,
    DataSystemNuisances,
    nuisances_for_mode,
    prior_with_nuisances,
)
from downwash.records import Record
from downwash.spectra import Spectrum, record_spectrum

__all__ = ["NUISANCE_MODES", "Maneuver", "maneuver_from_record", "maneuver_prior",
           "record_nuisances"]


@dataclass(frozen=True)
class Maneuver:
    """A campaign's maneuver, ready for its own (stage-1) posterior.

    Parameters
    ----------
    label : str
        Its name in the campaign (the record's stem); the JSON's
        ``maneuvers.<label>``.
    spectrum : Spectrum
        The maneuver's spectrum (its trim and end terms).
    model : ShortPeriodModel
        The model at the maneuver's own flight condition.
    prior : PriorSet
        The prior file loaded for this model: its ``[parameters]`` are the
        maneuver's stage-1 prior, its ``[population]`` tables the campaign's
        (with the data-system nuisances' tables appended, :func:`maneuver_prior`).
    conditions : dict
        Its flight-condition variables (:func:`~downwash.campaign.conditions.condition_values`).
    truth : dict, optional
        True values of a simulated record.
    source : str
        The record's file ("" for one made in memory).
    nuisances : DataSystemNuisances
        Its data-system nuisances and their priors (empty: none marginalised).
    data_system : tuple of str
        The parameters of the effects the nuisances (or the prior file's
        tables of nuisance parameters) added to the model asked for: each
        maneuver's own, never pooled (:func:`maneuver_prior`).
    asked_model : str
        The model asked for, before the nuisances' effects ("": ``model``'s name).
    """

    label: str
    spectrum: Spectrum
    model: ShortPeriodModel
    prior: PriorSet
    conditions: dict[str, float] = field(default_factory=dict)
    truth: dict[str, float] | None = None
    source: str = ""
    nuisances: DataSystemNuisances = field(default_factory=DataSystemNuisances)
    data_system: tuple[str, ...] = ()
    asked_model: str = ""

    @property
    def aircraft(self) -> Aircraft:
        """The maneuver's aircraft."""
        return self.model.aircraft

    @property
    def model_name(self) -> str:
        """The model asked for (the campaign's), without the data-system nuisances' effects."""
        return self.asked_model or self.model.name

    @property
    def shared(self) -> tuple[str, ...]:
        """The free parameters every maneuver has (the prior file's, not the data system's)."""
        return tuple(p for p in self.prior.free if p not in self.data_system)

    @property
    def fit_prior(self) -> dict[str, tuple[float, float]] | None:
        """The Gaussian priors of the start fit (the sampled nuisances', as ``sample``'s)."""
        return self.nuisances.gaussian(self.model) or None


def record_nuisances(record: Record, model: ShortPeriodModel, aircraft: Aircraft,
                     mode: str = "auto", *, report: CompatibilityReport | None = None
                     ) -> DataSystemNuisances:
    """One record's data-system nuisances for a model, as ``downwash sample`` builds them.

    Parameters
    ----------
    record : Record
        The maneuver.
    model : ShortPeriodModel
        The model asked for (its outputs say what is identifiable).
    aircraft : Aircraft
        The aircraft flown (its sensor positions).
    mode : {"auto", "none"}
        ``"none"``: no nuisances.
    report : CompatibilityReport, optional
        The record's kinematic check with ``aircraft`` (made here when not given).

    Raises
    ------
    SettingsError
        For a ``mode`` not in :data:`NUISANCE_MODES`.
    """
    def priors() -> list:
        return [(report if report is not None else check_record(record, aircraft=aircraft))
                .priors]

    return nuisances_for_mode(priors, model, aircraft=aircraft, mode=mode)


def maneuver_prior(text: str, source: str, model: ShortPeriodModel,
                   nuisances: DataSystemNuisances, *, aircraft: Aircraft | None = None,
                   outputs: Sequence[str] | None = None
                   ) -> tuple[ShortPeriodModel, PriorSet, tuple[str, ...]]:
    """A maneuver's model, stage-1 prior and own parameters, with its data-system nuisances.

    :func:`downwash.priors.nuisances.prior_with_nuisances` (``sample``'s):
    the model gets the nuisances' effects, the prior file's text their tables
    (a table the file has wins). The parameters of the effects added are the
    maneuver's own (returned third): never pooled.

    Returns
    -------
    model : ShortPeriodModel
    prior : PriorSet
    data_system : tuple of str
    """
    extended, prior = prior_with_nuisances(text, source, model, nuisances, aircraft=aircraft,
                                           outputs=outputs)
    own = tuple(p for p in extended.parameter_names if p not in model.parameter_names)
    return extended, prior, own


def maneuver_from_record(record: Record, model: str, prior: str | Path, *,
                         band: tuple[float, float] | None = None,
                         aircraft: Aircraft | None = None, label: str | None = None,
                         nuisances: str = "auto") -> Maneuver:
    """A campaign maneuver from a record: its spectrum, model and prior.

    The model is built at the record's own flight condition, on the outputs
    the record measures (alpha, q, az); the prior file is loaded for it, with
    the record's data-system nuisances (:func:`record_nuisances`,
    :func:`maneuver_prior`) unless ``nuisances`` is ``"none"``.

    Parameters
    ----------
    record : Record
        The maneuver (aircraft and flight condition from its sidecar or file).
    model : str
        Model name (``quasi-steady``, ``unsteady-downwash+time-delay`` ...);
        not ``+bias`` (the command line removes the drifts first).
    prior : str or Path
        The prior file.
    band : (float, float), optional
        Analysis band [rad/s] (default: the record's own).
    aircraft : Aircraft, optional
        Instead of the record's.
    label : str, optional
        Default: the record's name (its file stem).
    nuisances : {"auto", "none"}
        Marginalise the record's data-system nuisances (default), or not.

    Raises
    ------
    SettingsError
        If the record has no aircraft or flight condition, for ``+bias``, or
        for an unknown ``nuisances``.
    """
    where = record.source or record.name
    aircraft = aircraft if aircraft is not None else record.aircraft
    if aircraft is None or record.flight is None:
        raise SettingsError(f"{where}: no aircraft or flight condition in the record; pass "
                            "aircraft= and give the sidecar a [flight] table")
    if "bias" in model.split("+")[1:]:
        raise SettingsError(f"model {model}: the bias drifts are removed from the records "
                            "first (downwash campaign does it); build the maneuver from the "
                            "model without +bias")
    spectrum = record_spectrum(record, band)
    built = build_model(model, aircraft, record.flight, outputs=spectrum.output_names)
    found = record_nuisances(record, built, aircraft, nuisances)
    text, source = read_prior_file(prior)
    extended, loaded, own = maneuver_prior(text, source, built, found, aircraft=aircraft,
                                           outputs=spectrum.output_names)
    return Maneuver(label=label or record.name, spectrum=spectrum, model=extended,
                    prior=loaded, conditions=condition_values(record, spectrum),
                    truth=dict(record.truth) if record.truth else None, source=record.source,
                    nuisances=found, data_system=own, asked_model=built.name)
