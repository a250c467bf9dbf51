"""Inner-loop (real-time) controller adaptation, chapter 4 of the dissertation.

One small interface, :class:`Adapter` (reset / propose / observe /
converged / best / optimum_variance / reduced_mask), and three laws:

- :class:`ExtremumSeeking` - multiparameter sinusoidal ES (section 4.2, eq 50);
- :class:`EntropyDoE` - entropy-based continuous DoE (section 4.3, eqs 52-62);
- :class:`RGPAdapter` - recursive-GP adaptation with colored noise, RGP-C
  (section 4.4, eqs 63-90); ``white_noise=True`` gives plain RGP.

Each runs inside :func:`codesign.episode.run_episode` or on its own against a
real rig: call ``propose(t)``, apply the parameters, measure J_inst, call
``observe(t, p_c, J_inst)``, until ``converged``.  See docs/inner.md.
"""
from .base import Adapter, ParameterSpace, DEFAULT_MEMORY_LIMIT, flatness, regular_grid
from .extremum_seeking import ExtremumSeeking, check_frequencies, default_frequencies
from .entropy_doe import EntropyDoE, quadratic_regressors, linear_regressors
from .rgpc_filter import RGPCFilter, KALMAN_UPDATES
from .rgp import RGPAdapter, optimum_moments_mc, optimum_moments_independent, fit_hyperparameters

__all__ = ["Adapter", "ParameterSpace", "DEFAULT_MEMORY_LIMIT", "flatness", "regular_grid",
           "ExtremumSeeking", "check_frequencies", "default_frequencies",
           "EntropyDoE", "quadratic_regressors", "linear_regressors",
           "RGPAdapter", "RGPCFilter", "KALMAN_UPDATES", "optimum_moments_mc", "optimum_moments_independent",
           "fit_hyperparameters", "STRATEGIES", "make_adapter", "build_adapter"]

#: Strategy names accepted by :func:`make_adapter` (and scenario files' inner.strategy).
STRATEGIES = {
    "extremum_seeking": ExtremumSeeking,
    "entropy_doe": EntropyDoE,
    "rgp": RGPAdapter,
}


def make_adapter(kind, names, lower, upper, sense="min", dt=0.025, **settings):
    """Build the adapter called ``kind`` (a key of :data:`STRATEGIES`).

    Parameters
    ----------
    kind : str
        "extremum_seeking", "entropy_doe" or "rgp" (RGP-C; pass
        white_noise=True for plain RGP).
    names, lower, upper : controller parameter names and SI bounds
    sense : {"min", "max"}
    dt : float
        Sample time, s.
    **settings
        The adapter's own keyword settings (see its class).

    Raises
    ------
    ValueError
        Unknown kind or setting, or a setting out of range (the message names it).
    """
    try:
        cls = STRATEGIES[kind]
    except (KeyError, TypeError):
        raise ValueError(f"strategy: {kind!r} is not one of {', '.join(STRATEGIES)}") from None
    try:
        return cls(names, lower, upper, sense, dt, **settings)
    except TypeError as exc:
        if "unexpected keyword argument" in str(exc):
            import inspect

            known = [p for p in inspect.signature(cls).parameters
                     if p not in ("names", "lower", "upper", "sense", "dt")]
            bad = [k for k in settings if k not in known]
            raise ValueError(f"{', '.join(bad)}: not a setting of {kind}; known settings: {', '.join(known)}") from None
        raise


def build_adapter(spec, sense="min", dt=0.025):
    """The adapter of a :class:`codesign.specs.AdapterSpec`."""
    return make_adapter(spec.kind, spec.names, spec.lower, spec.upper, sense=sense, dt=dt, **spec.settings)
