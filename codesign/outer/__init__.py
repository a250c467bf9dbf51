"""Outer-loop (plant-level) iteration tools, chapter 3 of the dissertation.

- :class:`CandidateSet` -- the plant design space as a grid, with the
  reduced space P as a mask that only shrinks;
- :class:`GaussianProcess` -- GP response surface (eqs 40-43, per-episode
  noise of eq 90);
- :func:`local_penalisation_batch` -- batch Bayesian optimisation by local
  penalisation (eqs 44-46);
- :func:`g_optimal_batch`, :class:`DistanceWeightedRegression`,
  :func:`z_test_mask` -- G-optimal DoE, eqs 30-35;
- :func:`confidence_mask` -- confidence-bound reduction, eqs 47-49;
- :func:`maximin_latin_hypercube` -- the seeded space-filling first batch;
- :class:`FeasibilityClassifier` -- P(a design succeeds), GP classification
  on the failed and successful episodes;
- :class:`GPBatchBO` (section 3.2) and :class:`GOptimalDoE` (section 3.1) --
  the two strategies as propose / tell / exclude / update objects, and
  :class:`LatinHypercubeSearch`, the model-free baseline, built by
  :func:`make_strategy`.

See docs/outer.md.
"""
from .space import CandidateSet, default_points_per_axis
from .gp import GaussianProcess, NOISE_MODES, robust_cholesky, negative_log_marginal_likelihood
from .batch_bo import (ACQUISITIONS, lipschitz_constant, penaliser, log_penaliser, acquisition_log_values,
                       local_penalisation_batch, maximin_batch, maximin_latin_hypercube, smallest_distance)
from .feasibility import FeasibilityClassifier
from .gdoe import (quadratic_regressors, g_criterion, g_optimal_batch, g_efficiency, DistanceWeightedRegression,
                   z_test_mask)
from .reduction import confidence_mask, perceived_optimum, flatness_percent
from .strategies import IterationSummary, GPBatchBO, GOptimalDoE, LatinHypercubeSearch, STRATEGIES, make_strategy

__all__ = ["CandidateSet", "default_points_per_axis",
           "GaussianProcess", "NOISE_MODES", "robust_cholesky", "negative_log_marginal_likelihood",
           "ACQUISITIONS", "lipschitz_constant", "penaliser", "log_penaliser", "acquisition_log_values",
           "local_penalisation_batch", "maximin_batch", "maximin_latin_hypercube", "smallest_distance",
           "FeasibilityClassifier",
           "quadratic_regressors", "g_criterion", "g_optimal_batch", "g_efficiency", "DistanceWeightedRegression",
           "z_test_mask",
           "confidence_mask", "perceived_optimum", "flatness_percent",
           "IterationSummary", "GPBatchBO", "GOptimalDoE", "LatinHypercubeSearch", "STRATEGIES", "make_strategy"]
