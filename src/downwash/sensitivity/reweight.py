"""The fast path of a prior-sensitivity study: reference draws reweighted to a new prior.

:func:`reweight_blocker` says whether a pair of priors leaves the likelihood
unchanged; :func:`importance_weights` gives the Pareto-smoothed importance
weights and their diagnostics (:class:`Reweighting`, whose
:meth:`Reweighting.verdict` decides whether they may stand for a new run);
:func:`reweighted_tree` makes the result file of the new prior from them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import logsumexp

from downwash.errors import SettingsError
from downwash.priors import PriorSet
from downwash.results import schema

__all__ = ["DEFAULT_MAX_PARETO_K", "DEFAULT_MIN_BOUNDARY_SD", "DEFAULT_MIN_ESS",
           "DEFAULT_MIN_ESS_FRACTION", "Reweighting", "importance_weights", "reweight_blocker",
           "reweighted_tree"]

DEFAULT_MIN_ESS = 1000.0
"""Least Kish effective sample size of the importance weights for the fast path."""

DEFAULT_MIN_ESS_FRACTION = 0.10
"""Least Kish effective sample size, as a fraction of the reference draws."""

DEFAULT_MAX_PARETO_K = 0.7
"""Largest Pareto shape of the importance weights for the fast path."""

DEFAULT_MIN_BOUNDARY_SD = 5.0
"""Least distance [reference posterior sd] of the draws from a support edge the new
prior crosses."""


def reweight_blocker(reference: PriorSet, prior: PriorSet) -> str | None:
    """Why reference draws cannot be reweighted to ``prior`` (None if they can).

    Reweighting is valid only when the likelihood is the same function of the
    same sampled vector: the same free, fixed (values) and tied (source and
    factor) parameters and the same noise model and treatment. (Where the new prior's
    support reaches beyond the reference prior's, the draws never visit the
    extra region; :func:`importance_weights` measures how far the reference
    posterior keeps from that boundary and :meth:`Reweighting.verdict`
    refuses draws that come close to it.)

    Parameters
    ----------
    reference, prior : PriorSet

    Returns
    -------
    str or None
        A short reason, or None.
    """
    if tuple(reference.names) != tuple(prior.names):
        return "different model parameters"
    if reference.fixed != prior.fixed:
        diff = sorted(k for k in set(reference.fixed) | set(prior.fixed)
                      if reference.fixed.get(k) != prior.fixed.get(k))
        return f"different fixed parameters ({', '.join(diff)}): must resample"
    if reference.ties != prior.ties:
        diff = sorted(k for k in set(reference.ties) | set(prior.ties)
                      if reference.ties.get(k) != prior.ties.get(k))
        return f"different ties ({', '.join(diff)}): must resample"
    if reference.free != prior.free:
        diff = sorted(set(reference.free) ^ set(prior.free))
        return f"different free parameters ({', '.join(diff)}): must resample"
    if reference.noise_treatment != prior.noise_treatment:
        return "different noise treatment: must resample"
    if reference.noise_model != prior.noise_model:
        return (f"different noise model ({reference.noise_model} and {prior.noise_model}): "
                "must resample")
    if reference.frequencies_per_band != prior.frequencies_per_band:
        return "different frequencies per noise band: must resample"
    if reference.noise_treatment == "sampled" and reference.noise_scale != prior.noise_scale:
        return "different noise scale (coefficient or time): must resample"
    if reference.sampled_names != prior.sampled_names:
        return "different sampled quantities: must resample"
    return None


@dataclass(frozen=True)
class Reweighting:
    """Importance weights from a reference posterior to a new prior.

    Attributes
    ----------
    log_weights : ndarray
        Normalised log weights (``logsumexp == 0``), PSIS-smoothed, shape
        ``(chain, draw)`` of the reference result.
    ess : float
        Kish effective sample size ``1 / sum(w^2)``.
    n_draws : int
        Number of reference draws.
    pareto_k : float or None
        Pareto shape of the weights' upper tail; None when the weights are
        constant (the priors differ by a constant factor on the draws).
    r_eff : float
        Relative efficiency of the reference draws used by PSIS (their
        effective sample size over their number, from the log ratio).
    boundary_sd : float or None
        Where the new prior's support reaches beyond the reference prior's:
        the least distance of a reference draw from such a boundary, in
        reference posterior sds (a draw far inside means the likelihood, hence
        the new posterior, is negligible beyond it). None when the new
        support lies inside the reference's.
    boundary_name : str or None
        The parameter whose boundary is nearest.
    """

    log_weights: np.ndarray
    ess: float
    n_draws: int
    pareto_k: float | None
    r_eff: float
    boundary_sd: float | None = None
    boundary_name: str | None = None

    @property
    def ess_fraction(self) -> float:
        """Kish effective sample size over the number of draws."""
        return self.ess / self.n_draws

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights, shape ``(chain, draw)``."""
        return np.exp(self.log_weights)

    def verdict(self, *, min_ess: float = DEFAULT_MIN_ESS,
                min_ess_fraction: float = DEFAULT_MIN_ESS_FRACTION,
                max_pareto_k: float = DEFAULT_MAX_PARETO_K,
                min_boundary_sd: float = DEFAULT_MIN_BOUNDARY_SD) -> tuple[bool, str]:
        """Whether the weights are good enough to stand for a new run, and why.

        Parameters
        ----------
        min_ess, min_ess_fraction, max_pareto_k : float
            Thresholds on the Kish effective sample size and the Pareto shape.
        min_boundary_sd : float
            Least distance of the reference draws, in reference posterior sds,
            from a boundary of the reference prior's support that the new
            prior reaches beyond.

        Returns
        -------
        ok : bool
        reason : str
        """
        k = "constant weights" if self.pareto_k is None else f"Pareto k {self.pareto_k:.2f}"
        facts = f"ESS {self.ess:.0f} of {self.n_draws} ({100 * self.ess_fraction:.0f}%), {k}"
        problems = []
        if self.ess < min_ess:
            problems.append(f"ESS < {min_ess:g}")
        if self.ess_fraction < min_ess_fraction:
            problems.append(f"ESS < {100 * min_ess_fraction:g}% of the draws")
        if self.pareto_k is not None and not self.pareto_k < max_pareto_k:
            problems.append(f"k >= {max_pareto_k:g}")
        if self.boundary_sd is not None:
            facts += (f", draws {self.boundary_sd:.1f} sd from the edge of the reference "
                      f"support of {self.boundary_name}")
            if not self.boundary_sd >= min_boundary_sd:
                problems.append(f"the new prior reaches beyond the reference support of "
                                f"{self.boundary_name}, which the draws come within "
                                f"{min_boundary_sd:g} sd of")
        if problems:
            return False, f"{facts}: {', '.join(problems)}; resampled"
        return True, f"{facts}: reweighted"


def _logsumexp(x: np.ndarray) -> float:
    return float(logsumexp(x))


def importance_weights(tree, reference: PriorSet, prior: PriorSet) -> Reweighting:
    """Pareto-smoothed importance weights taking reference draws to a new prior.

    Parameters
    ----------
    tree : xarray.DataTree
        The reference result (sampled under ``reference``).
    reference : PriorSet
        The prior the draws were sampled under.
    prior : PriorSet
        The new prior; :func:`reweight_blocker` must return None for the pair.

    Returns
    -------
    Reweighting

    Raises
    ------
    SettingsError
        If the pair cannot be reweighted (see :func:`reweight_blocker`).
    """
    # not the arviz meta package, which imports arviz-plots (about 0.5 s) with it
    import arviz_stats as az  # ESS: loads only when a study reweights
    from arviz_stats.base import array_stats  # PSIS: likewise

    blocker = reweight_blocker(reference, prior)
    if blocker is not None:
        raise SettingsError(f"{prior.source}: cannot reweight {reference.source}: {blocker}")
    names = list(reference.sampled_names)
    shape = tree[schema.POSTERIOR][names[0]].shape
    _, theta = schema.posterior_matrix(tree, names)
    n = theta.shape[0]
    edge = _boundary_distance(theta, names, reference, prior)
    with np.errstate(invalid="ignore"):
        log_ratio = prior.log_prior(theta) - reference.log_prior(theta)
    log_ratio = np.where(np.isnan(log_ratio), -np.inf, log_ratio)
    finite = np.isfinite(log_ratio)
    if not np.any(finite):
        return Reweighting(log_weights=np.full(shape, -np.inf), ess=0.0, n_draws=n,
                           pareto_k=math.inf, r_eff=1.0, **edge)
    spread = float(np.ptp(log_ratio[finite]))
    if spread <= 1e-12 * max(1.0, float(np.max(np.abs(log_ratio[finite])))):
        # the same ratio wherever the new prior has support (a narrower Uniform window,
        # say): the weights are exact and equal there, with no tail to smooth
        n_in = int(np.sum(finite))
        lw = np.where(finite, -math.log(n_in), -np.inf)
        return Reweighting(log_weights=lw.reshape(shape), ess=float(n_in), n_draws=n,
                           pareto_k=None, r_eff=1.0, **edge)
    lr = np.where(finite, log_ratio, -np.inf).reshape(shape)
    clipped = np.where(np.isfinite(lr), lr, np.min(log_ratio[finite]) - 50.0)
    r_eff = float(np.clip(az.ess(clipped, method="mean") / n, 0.05, 1.0))
    lw, khat = array_stats.psislw(-log_ratio, r_eff=r_eff)
    lw = np.where(finite, lw, -np.inf)
    lw = lw - _logsumexp(lw)
    w = np.exp(lw)
    ess = float(1.0 / np.sum(w * w))
    return Reweighting(log_weights=lw.reshape(shape), ess=ess, n_draws=n,
                       pareto_k=float(khat), r_eff=r_eff, **edge)


def _boundary_distance(theta: np.ndarray, names: Sequence[str], reference: PriorSet,
                       prior: PriorSet) -> dict[str, Any]:
    """Nearest approach of the draws to a reference support edge the new prior crosses."""
    best: tuple[float, str] | None = None
    for j, name in enumerate(names):
        lo, hi = prior.distributions[name].support
        rlo, rhi = reference.distributions[name].support
        x = theta[:, j]
        sd = float(np.std(x, ddof=1)) if x.size > 1 else 0.0
        for crossed, edge in ((lo < rlo, rlo), (hi > rhi, rhi)):
            if not crossed:
                continue
            dist = float(np.min(np.abs(x - edge)) / sd) if sd > 0 else 0.0
            if best is None or dist < best[0]:
                best = (dist, name)
    if best is None:
        return {"boundary_sd": None, "boundary_name": None}
    return {"boundary_sd": best[0], "boundary_name": best[1]}


def _systematic_resample(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = weights.size
    cum = np.cumsum(weights)
    cum /= cum[-1]
    u = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(cum, u, side="right"), n - 1)


def reweighted_tree(tree, reference: PriorSet, prior: PriorSet, weights: Reweighting, *,
                    seed: int = 0, command: str | None = None):
    """A result tree for ``prior`` made from reweighted reference draws.

    The posterior, sample-statistics and log-likelihood groups hold the
    reference draws resampled by the weights (systematic resampling: every
    draw appears ``floor`` or ``ceil`` of ``N w`` times), so that tools that
    read results see draws of the new posterior. ``log_prior`` and ``lp``
    are those of the new prior. The ``importance`` group keeps
    ``reference_log_weight`` (the weights of the reference draws) and
    ``source_draw`` (the flat index of the reference draw behind each draw).

    Parameters
    ----------
    tree : xarray.DataTree
        The reference result.
    reference, prior : PriorSet
        The reference and the new prior.
    weights : Reweighting
        From :func:`importance_weights`.
    seed : int
        Seed of the resampling.
    command : str, optional
        Command line to record.

    Returns
    -------
    xarray.DataTree
    """
    rng = np.random.default_rng(seed)
    shape = weights.log_weights.shape
    idx = _systematic_resample(weights.weights.reshape(-1), rng)
    new = schema.resampled(tree, idx)
    _, theta = schema.posterior_matrix(new, list(prior.sampled_names))
    schema.set_log_prior(new, prior.log_prior(theta).reshape(shape))
    new[schema.IMPORTANCE] = schema.importance_group(weights.log_weights, idx.reshape(shape), new)
    attrs = dict(new.attrs)
    attrs.update(schema.reweighting_attrs(prior, reference=reference.source, ess=weights.ess,
                                          ess_fraction=weights.ess_fraction,
                                          pareto_k=weights.pareto_k, seed=seed))
    if command is not None:
        attrs[schema.COMMAND] = command
    new.attrs = attrs
    return new
