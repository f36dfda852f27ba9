"""The result file's schema: the one place that knows a result DataTree's layout.

Every writer (:func:`downwash.results.build_datatree`, the sensitivity
stage's reweighted trees, its run cache and jobs) and every reader (plots'
callers, the ``summary``, ``corner``, ``bode`` and ``compare`` commands)
goes through the names and functions here; none spells a group, an attribute
key or a ``constant_data`` variable itself.

Layout of a result file (NetCDF-4, written with the netCDF4 engine):

``posterior``
    One variable per sampled quantity (and per tied parameter, derived),
    dims ``(chain, draw)``: chains are emcee walkers, draws the post-burn-in,
    thinned steps.
``sample_stats``
    ``lp`` (log posterior), ``log_likelihood`` and ``log_prior`` totals,
    ``accepted`` (whether the walker moved at that step).
``log_likelihood``
    ``spectrum``, dims ``(chain, draw, coefficient)``: the pointwise
    log-likelihood of every Fourier coefficient of every output and maneuver,
    computed after sampling on the stored draws only (for PSIS-LOO).
``observed_data``
    Real and imaginary parts of every maneuver's output spectra
    (``outputs_real_<i>``, ``outputs_imag_<i>``, dims ``(output_<i>, frequency_<i>)``).
``constant_data``
    Per maneuver ``i``: frequencies ``omega_<i>`` [rad/s], the input spectrum
    (``inputs_real_<i>``, ``inputs_imag_<i>``), the plug-in noise PSD of each
    output (``end_weights_<i>``), ``duration_<i>``, ``dt_<i>`` (NaN when
    unknown) and ``end_terms_<i>``; the coefficient index
    (``coefficient_maneuver``, ``coefficient_output``, ``coefficient_frequency``)
    of the log-likelihood; fixed parameters (``fixed_<name>``).
``importance`` (reweighted results of a sensitivity study only)
    ``reference_log_weight`` and ``source_draw``, dims ``(chain, draw)``.
Campaign results (``downwash campaign``, format ``downwash-campaign-1``)
    ``posterior``: each maneuver's quantities dims ``(chain, draw, maneuver)``
    (``maneuver`` the record stems); the population's ``mean_<P>``,
    ``between_sd_<P>``, ``predictive_<P>`` (a new maneuver at the reference
    condition) dims ``(chain, draw)`` and ``trend_<P>`` dims ``(chain, draw,
    condition)``. ``sample_stats``: ``log_likelihood`` (the campaign's),
    ``draw_index`` (the stage-1 draw each maneuver holds). ``log_likelihood``:
    ``maneuvers`` dims ``(chain, draw, maneuver)``, each maneuver's
    log-likelihood (PSIS-LOO leaving one maneuver out). ``constant_data``:
    the separate (stage-1) posterior mean and sd of each free parameter
    (``separate_mean_<P>``, ``separate_sd_<P>``), the flight condition
    (``condition_<variable>``), the truth of simulated records
    (``truth_<P>``), the stage-1 effective sample sizes, stage-2 acceptance
    and importance ESS per maneuver. Root attributes: as a posterior's
    (seed, versions, prior, model, records), plus the ``by`` variables, the
    population priors, the stage-2 convergence facts and the summary
    (``campaign_summary``, the ``campaign --json`` layout).
Attributes of the root
    seed, package versions, the prior file's name and text, the model and its
    effects, each record's path and SHA-256, the command line, convergence
    facts (tau, steps, walkers, burn-in, thinning), rejection counts, the
    maximum-likelihood estimate with its Cramér-Rao covariance, and the truth
    when the data were simulated (JSON strings where structured); the
    ``sensitivity_*`` facts of a study's runs.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from downwash._version import __version__
from downwash.aircraft import parse_aircraft
from downwash.models import OUTPUTS as MODEL_OUTPUTS
from downwash.models import ShortPeriodModel, build_model
from downwash.priors import PriorSet, parse_prior
from downwash.spectra.spectrum import Spectrum

__all__ = [
    "CAMPAIGN_FORMAT", "FORMAT", "adjustment_attrs", "assemble_campaign", "attr_json",
    "campaign_summary", "end_weights", "is_campaign", "ml_covariance", "ml_estimates",
    "model_name", "noise_model", "population_variable", "posterior_columns", "posterior_matrix",
    "rebuild", "record_facts", "sampled_names", "stored_aircraft", "stored_labels",
    "stored_maneuvers", "stored_spectra", "stored_spectrum", "stored_units", "truth",
]

FORMAT = "downwash-posterior-1"
"""Value of the ``downwash_format`` attribute of every result file."""

# groups
POSTERIOR = "posterior"
SAMPLE_STATS = "sample_stats"
LOG_LIKELIHOOD = "log_likelihood"
OBSERVED = "observed_data"
CONSTANT = "constant_data"
IMPORTANCE = "importance"
DRAW_GROUPS = (POSTERIOR, SAMPLE_STATS, LOG_LIKELIHOOD)
"""Groups whose variables are indexed by ``(chain, draw)``."""

POINTWISE = "spectrum"
"""The pointwise log-likelihood variable (``log_likelihood`` group)."""
COEFFICIENT_INDEX = ("coefficient_maneuver", "coefficient_output", "coefficient_frequency")

# sample_stats variables, dims (chain, draw)
LP = "lp"
STAT_LOG_LIKELIHOOD = "log_likelihood"
STAT_LOG_PRIOR = "log_prior"
ACCEPTED = "accepted"
# importance variables
REFERENCE_LOG_WEIGHT = "reference_log_weight"
SOURCE_DRAW = "source_draw"

# root attributes that readers look up
FORMAT_KEY = "downwash_format"
SAMPLED_NAMES = "sampled_names"
TRUTH = "truth"
ML_ESTIMATES = "ml_estimates"
ML_STANDARD_ERRORS = "ml_standard_errors"
ML_STANDARD_ERRORS_CORRECTED = "ml_standard_errors_corrected"
ML_COVARIANCE = "ml_covariance"
LABELS = "labels"
RECORDS = "records"
MODEL = "model"
OUTPUTS = "outputs"
AIRCRAFT = "aircraft"
PRIOR_FILE = "prior_file"
PRIOR_TEXT = "prior_text"
CONVERGED = "converged"
TAU = "tau"
UNITS = "units"
EFFECTS = "effects"
NOISE_MODEL = "noise_model"
"""The likelihood's noise model (``white`` when absent: results written before it was stored)."""
NOISE_TREATMENT = "noise_treatment"
ML_NOISE_MODEL = "ml_noise_model"
LIKELIHOOD_ADJUSTMENT = "likelihood_adjustment"
"""``none`` or ``curvature`` (:mod:`downwash.likelihood.adjusted`); ``none`` when absent."""
ROBUST_RATIO = "robust_ratio"
"""The sandwich test's statistic (:mod:`downwash.estimation.sandwich_test`)."""
ROBUST_P_VALUE = "robust_p_value"
"""The sandwich test's p-value under the run's noise model (NaN: not tested)."""
# the run's facts
SEED = "seed"
VERSIONS = "versions"
COMMAND = "command"
CONVERGENCE_MESSAGE = "convergence_message"
N_STEPS = "n_steps"
N_WALKERS = "n_walkers"
BURN_IN = "burn_in"
THIN = "thin"
TAU_FACTOR = "tau_factor"
TAU_HISTORY = "tau_history"
ACCEPTANCE_FRACTION = "acceptance_fraction"
WALL_TIME = "wall_time_s"
RESUMED_AT = "resumed_at"
REJECTIONS = "rejections"
GUIDE = "guide"
"""JSON ``{source, evaluations, ess}``: the independence move's guide (``gaussian`` or
re-centred by the importance ``pilot``), the walker-evaluations its pilot spent and the
importance ESS of each round (:mod:`downwash.posterior.guide`); absent in older results."""
DRIFT_REMOVED = "drift_removed"
"""JSON ``{drift_<output>: [rate, standard error]}``: the ``+bias`` drifts taken out of the
records before sampling (the posterior is conditional on them); absent without bias."""
DYNAMIC_PRESSURE = "dynamic_pressure"
"""JSON ``{conditioned, qbar_range_percent, terms}``: the dynamic pressure's change over the
maneuver conditioned out of the records before sampling
(:mod:`downwash.estimation.dynamic_pressure`); absent where it was not (no airspeed, or
``--dynamic-pressure off``)."""
BAND_NOTES = "band_notes"
"""JSON list of :func:`downwash.estimation.band_reach.band_reach_notes`' sentences."""
DATA_SYSTEM_NUISANCES = "data_system_nuisances"
"""JSON of :meth:`downwash.priors.nuisances.DataSystemNuisances.to_json`: the data-system
nuisances the run sampled (and held fixed), each prior and where it comes from, and the
ones left out and why; absent where the run marginalised none (``--nuisances none``, or
results written before)."""
# a sensitivity study's facts about each run
SENSITIVITY_PATH = "sensitivity_path"
SENSITIVITY_KEY = "sensitivity_key"
SENSITIVITY_WALL_TIME = "sensitivity_wall_time_s"
SENSITIVITY_WORKER = "sensitivity_worker"
# a reweighted result's facts
REWEIGHTED_FROM = "reweighted_from"
IMPORTANCE_ESS = "importance_ess"
IMPORTANCE_ESS_FRACTION = "importance_ess_fraction"
PARETO_K = "pareto_k"
RESAMPLE_SEED = "resample_seed"
WEIGHTS_OF = "weights_of"
"""A weights file's reference result (a file name in the same folder): a sensitivity
study stores a reweighted run as its ``importance`` and ``sample_stats`` groups only, and
:func:`downwash.results.load_result` rebuilds the draws from the reference."""

# --------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------


@dataclasses.dataclass
class Groups:
    """The data of a result tree being assembled: variables, dims and coords per group."""

    observed: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    constant: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    dims: dict[str, list[str]] = dataclasses.field(default_factory=dict)
    coords: dict[str, Any] = dataclasses.field(default_factory=dict)


def add_maneuver(groups: Groups, i: int, spectrum: Spectrum, noise_psd: np.ndarray) -> None:
    """Store maneuver ``i``: its output spectra, input spectrum, noise PSD and timing."""
    out, const, dims = groups.observed, groups.constant, groups.dims
    out[f"outputs_real_{i}"] = spectrum.outputs.real
    out[f"outputs_imag_{i}"] = spectrum.outputs.imag
    dims[f"outputs_real_{i}"] = dims[f"outputs_imag_{i}"] = [f"output_{i}", f"frequency_{i}"]
    groups.coords[f"output_{i}"] = list(spectrum.output_names)
    groups.coords[f"frequency_{i}"] = np.arange(spectrum.n_freq)
    const[f"omega_{i}"] = spectrum.omega
    const[f"inputs_real_{i}"] = spectrum.inputs[0].real
    const[f"inputs_imag_{i}"] = spectrum.inputs[0].imag
    const[f"end_weights_{i}"] = noise_psd
    const[f"duration_{i}"] = np.array(float(spectrum.duration))
    const[f"dt_{i}"] = np.array(np.nan if spectrum.dt is None else float(spectrum.dt))
    const[f"end_terms_{i}"] = np.array(int(spectrum.end_terms), dtype=np.int8)
    dims[f"omega_{i}"] = dims[f"inputs_real_{i}"] = dims[f"inputs_imag_{i}"] = [
        f"frequency_{i}"]
    dims[f"end_weights_{i}"] = [f"output_{i}"]


def add_coefficient_index(groups: Groups, shapes: Sequence[tuple[int, int]]) -> None:
    """Store the (maneuver, output, frequency) of each pointwise log-likelihood column.

    ``shapes`` holds each maneuver's ``(n_outputs, n_freq)``.
    """
    idx_m, idx_o, idx_w = [], [], []
    for i, (n_out, n_f) in enumerate(shapes):
        idx_m += [i] * (n_out * n_f)
        idx_o += [o for o in range(n_out) for _ in range(n_f)]
        idx_w += list(np.tile(np.arange(n_f), n_out))
    groups.dims[POINTWISE] = ["coefficient"]
    for key, idx in zip(COEFFICIENT_INDEX, (idx_m, idx_o, idx_w), strict=True):
        groups.constant[key] = np.array(idx)
        groups.dims[key] = ["coefficient"]


def add_fixed(groups: Groups, fixed: Mapping[str, float]) -> None:
    """Store the values of the parameters the prior holds fixed."""
    for name, value in fixed.items():
        groups.constant[f"fixed_{name}"] = np.array(value)


def json_attrs(values: Mapping[str, Any]) -> dict[str, str]:
    """Structured attribute values encoded as the JSON strings a result stores."""
    return {k: json.dumps(v) for k, v in values.items()}


def aircraft_doc(model: ShortPeriodModel) -> dict:
    """The aircraft and flight condition as a sidecar-style TOML document (dict)."""
    a = model.aircraft
    nested = ("sensors", "limits")  # sub-tables: the keys given (a table holds no None)
    table = {k: v for k, v in dataclasses.asdict(a).items()
             if v is not None and k not in ("downwash", "extra", "reference", *nested)}
    for key in nested:
        if getattr(a, key, None) is not None:
            table[key] = {k: v for k, v in dataclasses.asdict(getattr(a, key)).items()
                          if v is not None}
    if a.downwash is not None:
        table["downwash"] = dataclasses.asdict(a.downwash)
    return {"aircraft": table, "flight": dataclasses.asdict(model.flight)}


def fit_attrs(fit) -> dict[str, str]:
    """The attributes recording a maximum-likelihood fit (estimates, bounds, covariance)."""
    free = list(fit.free)
    values = {ML_ESTIMATES: dict(zip(free, map(float, fit.estimates), strict=True)),
              ML_STANDARD_ERRORS: dict(zip(free, map(float, fit.standard_errors), strict=True)),
              ML_COVARIANCE: {"names": free, "matrix": fit.covariance.tolist()}}
    if fit.standard_errors_corrected is not None:
        values[ML_STANDARD_ERRORS_CORRECTED] = dict(zip(
            free, map(float, fit.standard_errors_corrected), strict=True))
    return json_attrs(values)


def truth_attrs(values: Mapping[str, float]) -> dict[str, str]:
    """The attribute recording the true parameter values (simulated data)."""
    return json_attrs({TRUTH: {k: float(v) for k, v in values.items()}})


def assemble(posterior: Mapping[str, np.ndarray], sample_stats: Mapping[str, np.ndarray],
             groups: Groups, attrs: Mapping[str, Any],
             pointwise: np.ndarray | None = None):
    """The arviz DataTree of a result from its parts.

    ``observed_data`` and ``log_likelihood`` are written when ``pointwise``
    (``(chain, draw, coefficient)``) is given, ``constant_data`` when it holds
    anything. The tree is the one :func:`arviz_base.from_dict` builds
    (``check_conventions=False``), made with xarray alone: importing arviz_base
    costs a sample process its lazy loader's ``inspect.stack()`` (looking for
    jax and numpyro), and nothing of it is needed to lay out arrays
    (``tests/results/test_assemble.py`` holds the two trees equal).
    """
    import xarray as xr  # only to build results

    data: dict[str, Any] = {POSTERIOR: dict(posterior), SAMPLE_STATS: dict(sample_stats)}
    if pointwise is not None:
        data[LOG_LIKELIHOOD] = {POINTWISE: pointwise}
        data[OBSERVED] = groups.observed
    if groups.constant:
        data[CONSTANT] = groups.constant
    tree = xr.DataTree.from_dict({
        group: _dataset(values, groups.dims, groups.coords,
                        () if "data" in group else SAMPLE_DIMS)
        for group, values in data.items()})
    tree.attrs = {FORMAT_KEY: FORMAT, **attrs}
    return tree


SAMPLE_DIMS = ("chain", "draw")
"""The leading dims of every variable of a draw group (arviz's ``data.sample_dims``)."""


def _dataset(values: Mapping[str, Any], dims: Mapping[str, Sequence[str]],
             coords: Mapping[str, Any], sample_dims: Sequence[str]):
    """One group as arviz lays it out.

    Sample dims first, then the named dims, then ``<name>_dim_<k>`` for the
    rest; integer coordinates where none are given.
    """
    import xarray as xr  # only to build results

    variables, used = {}, {}
    for name, value in values.items():
        array = np.asarray(value)
        named = [*sample_dims, *dims.get(name, [])]
        named += [f"{name}_dim_{k}" for k in range(array.ndim - len(named))]
        variables[name] = (named, array)
        used.update({d: n for d, n in zip(named, array.shape, strict=True)})
    attrs = {"created_at": datetime.datetime.now(datetime.UTC).isoformat(),
             "creation_library": "downwash", "creation_library_version": __version__,
             "creation_library_language": "Python", "sample_dims": list(sample_dims)}
    return xr.Dataset(variables, coords={d: coords[d] if d in coords else np.arange(n)
                                         for d, n in used.items()}, attrs=attrs)


def mark_sensitivity_run(tree, *, path: str | None = None, key: str | None = None,
                         wall_time_s: float | None = None, worker: str | None = None) -> None:
    """Record a sensitivity study's facts about one run in its tree's attributes."""
    facts = {SENSITIVITY_PATH: path, SENSITIVITY_KEY: key,
             SENSITIVITY_WALL_TIME: None if wall_time_s is None else float(wall_time_s),
             SENSITIVITY_WORKER: worker}
    tree.attrs.update({k: v for k, v in facts.items() if v is not None})


def adjustment_attrs(adjusted: bool, test) -> dict[str, Any]:
    """The attributes saying whether the likelihood was curvature-adjusted, and why.

    ``test``: the run's :class:`~downwash.estimation.sandwich_test.SandwichTest`
    (None: not tested, under another noise model than the fit's).
    """
    nan = float("nan")
    return {LIKELIHOOD_ADJUSTMENT: "curvature" if adjusted else "none",
            ROBUST_RATIO: nan if test is None else float(test.statistic),
            ROBUST_P_VALUE: nan if test is None else float(test.p_value)}


def guide_attrs(facts: Mapping[str, Any]) -> dict[str, str]:
    """The attribute recording the sampler's guide and its pilot (:data:`GUIDE`)."""
    return json_attrs({GUIDE: dict(facts)})


def pilot_evaluations(tree) -> int:
    """Walker-evaluations the guide's pilot spent before the chain (0 when not recorded)."""
    return int(attr_json(tree, GUIDE, {}).get("evaluations", 0))


def sensitivity_run_facts(tree) -> dict[str, Any]:
    """The sensitivity facts of a stored run: ``key``, ``wall_time_s``, ``worker``, ``path``."""
    a = tree.attrs
    return {"key": a.get(SENSITIVITY_KEY), "path": a.get(SENSITIVITY_PATH),
            "wall_time_s": float(a.get(SENSITIVITY_WALL_TIME, 0.0)),
            "worker": str(a.get(SENSITIVITY_WORKER, ""))}


def prior_attrs(prior: PriorSet) -> dict[str, str]:
    """The attributes naming a result's prior (file, text, labels, units)."""
    return {PRIOR_FILE: prior.source, PRIOR_TEXT: prior.text,
            **json_attrs({LABELS: prior.labels, UNITS: prior.units})}


def importance_group(log_weights: np.ndarray, source_draw: np.ndarray, tree):
    """The ``importance`` group of a reweighted result (on ``tree``'s chain/draw coords)."""
    import xarray as xr  # loads with the result trees it serves

    post = tree[POSTERIOR].to_dataset()
    return xr.Dataset({REFERENCE_LOG_WEIGHT: (("chain", "draw"), log_weights),
                       SOURCE_DRAW: (("chain", "draw"), source_draw.astype(np.int64))},
                      coords={"chain": post["chain"].values, "draw": post["draw"].values})


def resampled(tree, idx: np.ndarray):
    """A copy of ``tree`` whose draws are the flat draws ``idx`` of the original.

    Every ``(chain, draw)`` variable of the draw groups is resampled into a new
    array; the shapes and coordinates stay. The other arrays (the observed and
    constant data) are shared with ``tree``, as no result is changed in place.
    """
    new = tree.copy(deep=False)
    for group in DRAW_GROUPS:
        if group not in new.children:
            continue
        ds = new[group].to_dataset()
        for var in list(ds.data_vars):
            da = ds[var]
            if da.dims[:2] != ("chain", "draw"):
                continue
            flat = np.asarray(da.values).reshape((da.shape[0] * da.shape[1],) + da.shape[2:])
            ds[var] = da.copy(deep=False, data=np.take(flat, idx, axis=0).reshape(da.shape))
        new[group] = ds
    return new


def set_log_prior(tree, log_prior: np.ndarray) -> None:
    """Replace the draws' ``log_prior`` (and ``lp`` = log-likelihood + log-prior)."""
    stats = tree[SAMPLE_STATS].to_dataset()
    stats[STAT_LOG_PRIOR] = (("chain", "draw"), log_prior)
    stats[LP] = (("chain", "draw"), np.asarray(stats[STAT_LOG_LIKELIHOOD].values) + log_prior)
    tree[SAMPLE_STATS] = stats


def reweighting_attrs(prior: PriorSet, *, reference: str, ess: float, ess_fraction: float,
                      pareto_k: float | None, seed: int) -> dict[str, Any]:
    """The attributes of a result made by reweighting a reference run to ``prior``."""
    return {**prior_attrs(prior), SENSITIVITY_PATH: "reweighted", REWEIGHTED_FROM: reference,
            IMPORTANCE_ESS: float(ess), IMPORTANCE_ESS_FRACTION: float(ess_fraction),
            PARETO_K: float("nan") if pareto_k is None else float(pareto_k),
            RESAMPLE_SEED: int(seed)}


def weights_only(tree, reference_file: str):
    """A reweighted result as a weights file against ``reference_file``.

    It keeps the root attributes, the ``importance`` group (the reference
    draws' log-weights and the source draw of every resampled draw) and
    ``sample_stats`` (the new prior's ``log_prior`` and ``lp``), a few hundred
    kilobytes where the whole tree repeats the reference's pointwise
    log-likelihood (about 12 MB on the seed case); :func:`from_weights` rebuilds
    the tree.
    """
    import xarray as xr  # loads with the result trees it serves

    out = xr.DataTree.from_dict({SAMPLE_STATS: tree[SAMPLE_STATS].to_dataset(),
                                 IMPORTANCE: tree[IMPORTANCE].to_dataset()})
    out.attrs = {**tree.attrs, WEIGHTS_OF: str(reference_file)}
    return out


def from_weights(weights, reference):
    """The reweighted result a weights file (:func:`weights_only`) describes.

    The reference's draws taken at ``source_draw`` (every draw group: the
    posterior, the pointwise log-likelihood), the weights file's
    ``sample_stats`` and ``importance`` groups and attributes.
    """
    idx = np.asarray(weights[IMPORTANCE][SOURCE_DRAW].values).reshape(-1)
    new = resampled(reference, idx)
    new[SAMPLE_STATS] = weights[SAMPLE_STATS].to_dataset()
    new[IMPORTANCE] = weights[IMPORTANCE].to_dataset()
    new.attrs = {k: v for k, v in weights.attrs.items() if k != WEIGHTS_OF}
    return new


# --------------------------------------------------------------------------
# Campaign results
# --------------------------------------------------------------------------

CAMPAIGN_FORMAT = "downwash-campaign-1"
"""Value of the ``downwash_format`` attribute of a campaign result."""
MANEUVER_DIM = "maneuver"
CONDITION_DIM = "condition"
CAMPAIGN_POINTWISE = "maneuvers"
"""The campaign's pointwise log-likelihood variable: one column per maneuver."""
CAMPAIGN_SUMMARY = "campaign_summary"
BY = "by"
POPULATION_PRIORS = "population_priors"
POPULATION_KINDS = ("mean", "between_sd", "trend", "predictive")
"""The population's variables per pooled parameter ``P``: ``<kind>_<P>``."""


def population_variable(kind: str, name: str) -> str:
    """The posterior variable of a population quantity (``between_sd_Cm_alpha``)."""
    if kind not in POPULATION_KINDS:
        raise ValueError(f"{kind!r}: one of {POPULATION_KINDS}")
    return f"{kind}_{name}"


def assemble_campaign(posterior: Mapping[str, np.ndarray], sample_stats: Mapping[str, np.ndarray],
                      pointwise: np.ndarray, constant: Mapping[str, np.ndarray],
                      dims: Mapping[str, list[str]], coords: Mapping[str, Any],
                      attrs: Mapping[str, Any]):
    """The arviz DataTree of a campaign result from its parts (layout above)."""
    import arviz_base as az  # only to build results; not arviz (its plots load matplotlib)

    dims = {**dims, CAMPAIGN_POINTWISE: [MANEUVER_DIM]}
    data = {POSTERIOR: dict(posterior), SAMPLE_STATS: dict(sample_stats),
            LOG_LIKELIHOOD: {CAMPAIGN_POINTWISE: pointwise}, CONSTANT: dict(constant)}
    return az.from_dict(data, dims=dims, coords=dict(coords),
                        attrs={"/": {FORMAT_KEY: CAMPAIGN_FORMAT, **attrs}},
                        check_conventions=False)


def is_campaign(tree) -> bool:
    """Whether a result tree is a campaign's."""
    return tree.attrs.get(FORMAT_KEY) == CAMPAIGN_FORMAT


def campaign_summary(tree) -> dict:
    """The summary stored with a campaign result (the ``campaign --json`` layout)."""
    return dict(attr_json(tree, CAMPAIGN_SUMMARY, {}) or {})


# --------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------


def attr_json(tree, key: str, default: Any = None) -> Any:
    """Decode a JSON attribute of a result tree (``default`` when absent)."""
    value = tree.attrs.get(key)
    if value is None:
        return default
    if isinstance(value, bytes):
        value = value.decode()
    return json.loads(value) if isinstance(value, str) else value


def sampled_names(tree) -> list[str]:
    """The sampled quantities, in the sampler's order (else the posterior's variables)."""
    names = attr_json(tree, SAMPLED_NAMES)
    return list(names) if names is not None else list(tree[POSTERIOR].data_vars)


def truth(tree) -> dict[str, float]:
    """The true values recorded with simulated data (empty when none)."""
    return dict(attr_json(tree, TRUTH, {}) or {})


def ml_estimates(tree) -> dict[str, float]:
    """The maximum-likelihood estimate recorded with the result (empty when none)."""
    return dict(attr_json(tree, ML_ESTIMATES, {}) or {})


def ml_standard_errors(tree, *, corrected: bool = False) -> dict[str, float]:
    """The Cramér-Rao bounds of the ML fit (or those corrected for coloured residuals)."""
    key = ML_STANDARD_ERRORS_CORRECTED if corrected else ML_STANDARD_ERRORS
    return dict(attr_json(tree, key, {}) or {})


def ml_covariance(tree) -> tuple[list[str], np.ndarray] | None:
    """Names and Cramér-Rao covariance matrix of the ML fit, or None."""
    stored = attr_json(tree, ML_COVARIANCE)
    if stored is None:
        return None
    return list(stored["names"]), np.asarray(stored["matrix"], dtype=float)


def stored_units(tree) -> dict[str, str]:
    """The unit of each parameter as the prior recorded it (empty when none recorded)."""
    return dict(attr_json(tree, UNITS, {}) or {})


def noise_model(tree) -> str:
    """The noise model of the sampled likelihood (``white`` for older results)."""
    return str(tree.attrs.get(NOISE_MODEL, "white"))


def stored_labels(tree) -> dict[str, str]:
    """The LaTeX label of each parameter (empty when none recorded)."""
    return dict(attr_json(tree, LABELS, {}) or {})


def record_facts(tree) -> list[dict]:
    """Each maneuver's record: ``name``, ``source``, ``sha256``, ``notes``."""
    return list(attr_json(tree, RECORDS, []) or [])


def model_name(tree) -> str:
    """The name of the model that was sampled ("" when not recorded)."""
    return str(tree.attrs.get(MODEL, ""))


def converged(tree) -> bool:
    """The sampler's convergence verdict."""
    return bool(int(tree.attrs.get(CONVERGED, 0)))


def posterior_matrix(tree, names: Sequence[str] | None = None) -> tuple[list[str], np.ndarray]:
    """Posterior draws as a ``(n_samples, n_params)`` matrix of the sampled names."""
    if names is None:
        names = json.loads(tree.attrs[SAMPLED_NAMES])
    post = tree[POSTERIOR]
    cols = [np.asarray(post[n].values).reshape(-1) for n in names]
    return list(names), np.column_stack(cols)


def posterior_columns(tree, names: Sequence[str] | None = None
                      ) -> tuple[list[str], np.ndarray]:
    """Like :func:`posterior_matrix`, checking the names (default: the sampled ones).

    Raises
    ------
    ValueError
        If a name is not a posterior variable, or there is none.
    """
    names = sampled_names(tree) if names is None else list(names)
    have = list(tree[POSTERIOR].data_vars)
    missing = [n for n in names if n not in have]
    if missing:
        raise ValueError(f"not in the posterior: {missing}; it has {have}")
    if not names:
        raise ValueError("no parameters to plot")
    return posterior_matrix(tree, names)


def stored_maneuvers(tree) -> list[int]:
    """Indices of the maneuvers whose spectra a result stores (``observed_data``)."""
    if OBSERVED not in tree.children:
        return []
    return sorted(int(v.rsplit("_", 1)[1]) for v in tree[OBSERVED].data_vars
                  if v.startswith("outputs_real_"))


def stored_spectrum(tree, i: int) -> Spectrum:
    """The spectrum of maneuver ``i`` as stored (provenance from the ``records`` attribute).

    Results written before the timing was stored give ``duration`` inf, no
    ``dt`` and no end terms.

    Raises
    ------
    ValueError
        If the result stores no spectra or not that maneuver.
    """
    if OBSERVED not in tree.children or CONSTANT not in tree.children:
        raise ValueError("the result has no observed_data/constant_data (no spectra stored)")
    have = stored_maneuvers(tree)
    if i not in have:
        raise ValueError(f"maneuver {i}: the result has maneuvers {have}")
    obs, const = tree[OBSERVED], tree[CONSTANT]

    def value(key: str, default: float) -> float:
        return float(const[key].values) if key in const.data_vars else default

    z = np.asarray(obs[f"outputs_real_{i}"].values) + 1j * np.asarray(
        obs[f"outputs_imag_{i}"].values)
    u = np.asarray(const[f"inputs_real_{i}"].values) + 1j * np.asarray(
        const[f"inputs_imag_{i}"].values)
    dt = value(f"dt_{i}", np.nan)
    records = record_facts(tree)
    rec = records[i] if i < len(records) else {}
    return Spectrum(omega=np.asarray(const[f"omega_{i}"].values, dtype=float), inputs=u[None, :],
                    outputs=z, output_names=tuple(str(o) for o in obs[f"output_{i}"].values),
                    duration=value(f"duration_{i}", float("inf")),
                    dt=dt if np.isfinite(dt) else None,
                    end_terms=bool(int(value(f"end_terms_{i}", 0))),
                    name=str(rec.get("name", f"maneuver {i}")), source=str(rec.get("source", "")),
                    sha256=str(rec.get("sha256", "")), notes=tuple(rec.get("notes", ())))


def stored_spectra(tree) -> list[Spectrum]:
    """Every stored maneuver's spectrum, in maneuver order."""
    return [stored_spectrum(tree, i) for i in stored_maneuvers(tree)]


def has_timing(tree, i: int) -> bool:
    """Whether maneuver ``i``'s end terms and timing are stored (results of this version)."""
    return CONSTANT in tree.children and f"end_terms_{i}" in tree[CONSTANT].data_vars


def end_weights(tree, i: int) -> np.ndarray | None:
    """The plug-in noise PSD of each output of maneuver ``i`` (None when not stored)."""
    if CONSTANT not in tree.children or f"end_weights_{i}" not in tree[CONSTANT].data_vars:
        return None
    return np.asarray(tree[CONSTANT][f"end_weights_{i}"].values, dtype=float)


def stored_aircraft(tree, *, required: bool = False):
    """(Aircraft, FlightCondition) of a stored result, or None (a KeyError where ``required``)."""
    text = tree.attrs[AIRCRAFT] if required else tree.attrs.get(AIRCRAFT)
    return None if not text else parse_aircraft(json.loads(text), "<stored aircraft>")


def rebuild(tree) -> tuple[ShortPeriodModel, PriorSet]:
    """The model and prior of a stored result (from its attributes).

    Returns
    -------
    model : ShortPeriodModel
    prior : PriorSet
    """
    aircraft, flight = stored_aircraft(tree, required=True)
    outputs = attr_json(tree, OUTPUTS, list(MODEL_OUTPUTS))
    model = build_model(str(tree.attrs[MODEL]), aircraft, flight, outputs=outputs)
    prior = parse_prior(str(tree.attrs[PRIOR_TEXT]), str(tree.attrs[PRIOR_FILE]),
                        model.parameter_names, aircraft=aircraft, outputs=outputs)
    return model, prior.for_maneuvers(max(1, len(stored_maneuvers(tree))))
