r"""The estimation stage: frequency-domain output-error maximum likelihood with Cramér-Rao bounds.

The cost is the Whittle likelihood of :mod:`downwash.likelihood` with the
noise spectral densities estimated from the residuals (the relaxation
algorithm of Morelli and Klein: minimise over theta with the densities held,
re-estimate them from the residuals, repeat until the cost settles).
Minimisation is Levenberg-Marquardt (``scipy.optimize.least_squares``) on the
weighted real and imaginary residuals. Fixed parameters and linear ties are
handled by :class:`downwash.models.ParameterMap`.

Cramér-Rao bounds come from the Fisher information of the complex Gaussian
residuals, :math:`\\mathcal{I} = 2\\,\\mathrm{Re}\\sum J^H S^{-1} J`, with
:math:`J` the Jacobian of the predicted spectra (end terms profiled). They are
valid for independent frequencies (spacing 1/T); on a finer grid neighbouring
coefficients are correlated and the bounds come out too small.

The bounds assume the noise model is right. Real residuals are coloured
(modelling error, turbulence) and correlated between outputs in ways a noise
model describes only roughly; the coefficients at independent frequencies
stay (nearly) independent. The fit therefore also gives standard errors that
do not depend on the noise model being right: the sandwich
:math:`\mathcal{I}^{-1} \mathcal{M} \mathcal{I}^{-1}` whose meat
:math:`\mathcal{M} = \sum_f g_f g_f^T` is built from each frequency's
contribution :math:`g_f` to the score (:func:`cluster_robust_meat`: the
frequencies are the clusters of a cluster-robust covariance, each cluster
holding the real and imaginary parts of every output, in the jackknife form
CR3 that corrects for each frequency's leverage). It is the frequency-domain
counterpart, and a generalisation to several outputs, of the correction
Morelli and Klein apply in SIDPAC to the time-domain residual's
autocorrelation. Where the noise model is right it equals the Cramér-Rao
bound up to sampling error. On ATTAS-like records with moderate turbulence
(40 records, ``bands-correlated`` noise, the alpha-vane offset free) the
Cramér-Rao bounds' 90 % intervals held the truth 80 % of the time, the
sandwich's 88 %; on records without turbulence 88 % and 91 %.

The honest answer is to put the colour in the likelihood: ``fit(...,
noise_model="bands")`` or ``"bands-correlated"`` (:mod:`downwash.likelihood.bands`)
re-estimates a noise level per output and sub-band (or a cross-output
covariance :math:`S_k` per sub-band) in the relaxation, and the Cramér-Rao
bounds come from :math:`\mathcal{I} = 2\,\mathrm{Re}\sum_k\sum_{f\in k}
J_f^H S_k^{-1} J_f` (the whitened Jacobians, :func:`noise_information`).
``noise_model="auto"`` fits the white model and lets :func:`choose_noise_model`
decide from its residual (the rule is in its docstring).

Without a given start every fit is made from two starts (the equation-error
estimate and the model's nominal values) and the better kept: on an
independent simulator's turbulent records of an overdamped short period the
equation-error start alone ended 14 log-likelihood units below the optimum.
Under ``"auto"`` the coloured refit always starts from the white optimum and
from those two, a start given or not (diagnose's final answer gives one).

Layout
    :mod:`~downwash.estimation.fitting` (:func:`fit`: the relaxation and the
    Levenberg-Marquardt steps, the two starts, ``"auto"``),
    :mod:`~downwash.estimation.result` (:class:`FitResult`),
    :mod:`~downwash.estimation.information` (Jacobian of the predictions,
    Fisher information, score, the sandwich's meat),
    :mod:`~downwash.estimation.starts` (start values, the best of several fits),
    :mod:`~downwash.estimation.noise_choice` (:func:`choose_noise_model`),
    :mod:`~downwash.estimation.gaussian_prior` (the Gaussian prior of a MAP fit).
"""

from downwash.estimation.fitting import fit, second_optimum
from downwash.estimation.gaussian_prior import prior_terms
from downwash.estimation.information import (
    cluster_robust_meat,
    fisher_information,
    information_matrix,
    noise_information,
    prediction_jacobian,
    score_vector,
)
from downwash.estimation.noise_choice import NOISE_TEST_LEVEL, choose_noise_model
from downwash.estimation.result import FitResult
from downwash.estimation.starts import (
    SAME_OPTIMUM,
    best_fit,
    default_start,
    equation_error_start,
    laplace_log_mass,
)

__all__ = ["NOISE_TEST_LEVEL", "SAME_OPTIMUM", "FitResult", "best_fit", "choose_noise_model",
           "cluster_robust_meat", "default_start", "equation_error_start", "fisher_information",
           "fit", "information_matrix", "laplace_log_mass", "noise_information",
           "prediction_jacobian", "prior_terms", "score_vector", "second_optimum"]
