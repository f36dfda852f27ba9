"""The dynamic pressure's change over a maneuver, conditioned out of the records by a fit.

The physics and what it moves are :mod:`downwash.simulation.dynamic_pressure`'s;
here the estimators' side: :func:`pressure_conditioned` fits the model,
conditions the records with its terms and recomputes their spectra, as
``fit``, ``sample`` and ``diagnose`` do with ``--dynamic-pressure auto``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from downwash.estimation.fitting import fit
from downwash.estimation.starts import outside_physical_range
from downwash.records import Record
from downwash.simulation.dynamic_pressure import (
    condition_dynamic_pressure,
    pressure_ratios,
    short_period_terms,
)
from downwash.spectra.spectrum import Spectrum, record_spectrum

__all__ = ["PressureConditioning", "pressure_conditioned", "wants_conditioning"]


def wants_conditioning(records: Sequence[Record], choice: str = "off") -> bool:
    """Whether to condition: ``auto`` and every record measures airspeed."""
    return choice == "auto" and bool(records) and all(
        "airspeed" in r.channels for r in records)


@dataclass(frozen=True)
class PressureConditioning:
    r"""What :func:`pressure_conditioned` did: the terms used and the dynamic pressure's range.

    Attributes
    ----------
    terms : dict
        The fitted quasi-steady terms ``Za ... Md`` the forcing was built with.
    qbar_range : tuple of float
        Per record, the peak-to-peak of :math:`\epsilon_M` (the dynamic
        pressure's range over the maneuver, as a fraction of its trim).
    skipped : str
        Why the records were left as they were ("" where they were conditioned).
    """

    terms: dict
    qbar_range: tuple[float, ...]
    skipped: str = ""

    def to_json(self) -> dict:
        """``{"conditioned", "qbar_range_percent", "terms"}``, and ``"skipped"`` where it was."""
        out = {"conditioned": not self.skipped,
               "qbar_range_percent": [round(100.0 * r, 3) for r in self.qbar_range],
               "terms": dict(self.terms)}
        if self.skipped:
            out["skipped"] = self.skipped
        return out

    def sentence(self) -> str:
        """One line for a report."""
        ranges = ", ".join(f"{100 * r:.1f} %" for r in self.qbar_range)
        if self.skipped:
            return f"dynamic pressure (range {ranges} of trim) not conditioned: {self.skipped}"
        return (f"dynamic pressure: its change over the maneuver (range {ranges} of trim) "
                "conditioned out of alpha, q and az with the fitted derivatives")


def pressure_conditioned(records: Sequence[Record], spectra: Sequence[Spectrum], model,
                         fixed: Mapping[str, float] | None = None,
                         prior: Mapping[str, tuple[float, float]] | None = None
                         ) -> tuple[list[Record], list[Spectrum], PressureConditioning]:
    """Fit ``model`` to ``spectra``, condition the records with it, their spectra again.

    Each spectrum is recomputed on its own band and outputs. Where the fit
    leaves a derivative outside its physical range
    (:func:`~downwash.estimation.starts.outside_physical_range`: the data do
    not determine it) the records are left as they were: a forcing built from
    such terms would wreck them (measured on a JSBSim doublet in moderate
    turbulence: a lift slope of 2e6 from the white fit). Returns the records,
    their spectra and what was done. ``prior``: Gaussian priors of the fit
    (the data-system nuisances' where the model has them).
    """
    result = fit(list(spectra), model, fixed=fixed, prior=prior)
    terms = short_period_terms(model, result.theta)
    ranges = tuple(float(np.ptp(pressure_ratios(r)["moment"])) for r in records)
    wild = outside_physical_range(result)
    if wild:
        return (list(records), list(spectra), PressureConditioning(
            terms, ranges, f"the fit leaves {', '.join(wild)} outside the physical range"))
    out = [condition_dynamic_pressure(r, terms) for r in records]
    new = [record_spectrum(r, s.band, outputs=s.output_names, omega=s.omega,
                           end_terms=s.end_terms)
           .select_outputs(s.output_names) for r, s in zip(out, spectra, strict=True)]
    return out, new, PressureConditioning(terms, ranges)
