"""Is the truth inside the likelihood region, where the Wald interval says it is not?

For each JSBSim record (``jsbsim_records.py OUTDIR`` writes them), fits plain
``quasi-steady`` (band 0.63-12 rad/s, diagnose's band) under a noise model three
ways: from the package's default start, from the truth, and with the three Cm
derivatives fixed at the truth. Prints the Wald misses ``(estimate - truth)/SE``
of the default fit and the likelihood ratio ``2 (max logL free - logL Cm at
truth)``, to compare with chi-square(3) (99 %: 11.34). A large Wald miss with
a small ratio means the likelihood is far from Gaussian (or the default fit
stopped in a local optimum: then the fit from the truth has the higher logL),
not that the noise model rules the truth out. Per Cm, the profile ratio with that
one fixed at the truth (against chi-square(1), 95 %: 3.84) says whether a
profile-likelihood interval would cover it.

Run: ``python benchmarks/jsbsim_likelihood_ratio.py OUTDIR [NAME ...]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from downwash.estimation import fit
from downwash.models import build_model
from downwash.records import read_record
from downwash.spectra import record_spectrum

CM = ("Cm_alpha", "Cm_q", "Cm_delta_e")
BAND = (0.2 * np.pi, 12.0)  # [rad/s]


def _profile(spec, model, noise_model, truth, name, at_truth) -> float:
    """Max logL with ``name`` fixed at the truth: the best of two starts (the truth, and
    the fit with all three Cm at the truth) and of that fit itself, a feasible point
    (the optimiser does not always climb from it: a sign of the multimodal likelihood)."""
    return max(at_truth.loglik, *(fit(spec, model, noise_model=noise_model, start=start,
                                      fixed={name: truth[name]}).loglik
                                  for start in (dict(truth), at_truth.values)))


def main(argv=None) -> int:
    """Print one line per record and noise model."""
    args = sys.argv[1:] if argv is None else argv
    outdir = Path(args[0])
    names = args[1:] or sorted(p.stem for p in outdir.glob("*.csv"))
    for name in names:
        rec = read_record(outdir / f"{name}.csv")
        spec = record_spectrum(rec, BAND)
        model = build_model("quasi-steady", rec.aircraft, rec.flight)
        for noise_model in ("white", "bands-correlated"):
            free = fit(spec, model, noise_model=noise_model)
            from_truth = fit(spec, model, noise_model=noise_model, start=dict(rec.truth))
            at_truth = fit(spec, model, noise_model=noise_model,
                           fixed={p: rec.truth[p] for p in CM})
            table = free.estimate_table()
            wald = " ".join(f"{p}={(table[p][0] - rec.truth[p]) / max(table[p][1], 1e-300):+.1f}"
                            for p in CM)
            best = max(free.loglik, from_truth.loglik)
            ratio = 2 * (best - at_truth.loglik)
            # one Cm at a time: the profile ratio against chi-square(1) (95 %: 3.84)
            profile = " ".join(f"{p}={2 * (best - _profile(spec, model, noise_model, rec.truth, p, at_truth)):.1f}"  # noqa: E501
                               for p in CM)
            print(f"{name:26s} {noise_model:16s} Wald [{wald}] logL: default start "
                  f"{free.loglik:.1f}, truth start {from_truth.loglik:.1f}, Cm at truth "
                  f"{at_truth.loglik:.1f}; ratio {ratio:.1f}; profile [{profile}]", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
