"""Inner-loop adapters (codesign.inner): extremum seeking, entropy DoE, RGP / RGP-C.

No FMU: every test drives an adapter or filter with a known function plus
noise, with fixed seeds.
"""
import math

import numpy as np
import pytest
import scipy.stats
from filterpy.kalman import KalmanFilter

from codesign.inner import (Adapter, EntropyDoE, ExtremumSeeking, RGPAdapter, RGPCFilter, STRATEGIES,
                            fit_hyperparameters, make_adapter, optimum_moments_independent, optimum_moments_mc,
                            regular_grid)
from codesign.kernels import se_kernel


def ar1_noise(rng, n, var, psi):
    """n samples of stationary AR(1) noise with variance var and coefficient psi."""
    out = np.empty(n)
    e = rng.normal(0.0, math.sqrt(var))
    innov = math.sqrt(var * (1.0 - psi ** 2))
    for k in range(n):
        e = psi * e + innov * rng.standard_normal()
        out[k] = e
    return out


def run_closed_loop(adapter, f, p0, duration, dt, noise_var=0.0, psi=0.0, seed=0, stop_at_convergence=True):
    """The episode loop without a plant: propose, measure f + AR(1) noise, observe."""
    rng = np.random.default_rng(seed)
    adapter.reset(p0)
    n = int(round(duration / dt))
    noise = ar1_noise(rng, n, noise_var, psi) if noise_var > 0 else np.zeros(n)
    proposals = []
    for k in range(n):
        t = k * dt
        p = adapter.propose(t)
        proposals.append(p)
        adapter.observe(t + dt, p, f(p) + noise[k])
        if stop_at_convergence and adapter.converged:
            break
    return np.array(proposals)


# -- RGP / RGP-C filter -------------------------------------------------------

@pytest.mark.parametrize("white_noise", [True, False], ids=["RGP", "RGP-C"])
def test_fast_update_equals_filterpy_update(white_noise):
    """Rank-one update == filterpy's KalmanFilter.update with H = h' (1 x s),
    R = R', on the same measurements; h', R', y' formed here independently."""
    X = regular_grid(5, 2)  # s = 25
    ell, sf2, sn2, tau, dt, m = np.array([0.3, 0.4]), 1.5, 0.05, 0.8, 0.05, 0.7
    filt = RGPCFilter(X, ell, sf2, sn2, tau, dt, prior_mean=m, white_noise=white_noise)
    filt.reset()
    K = se_kernel(X, X, length_scale=ell, signal_var=sf2) + filt.jitter_used * np.eye(len(X))
    kf = KalmanFilter(dim_x=len(X), dim_z=1)
    kf.x = np.full((len(X), 1), m)
    kf.P = se_kernel(X, X, length_scale=ell, signal_var=sf2)
    kf.Q = np.zeros_like(kf.P)
    rng = np.random.default_rng(3)
    psi = math.exp(-dt / tau)
    prev = None
    for k in range(150):
        t = k * dt
        u = np.array([0.5 + 0.45 * math.sin(0.05 * k), 0.5 + 0.45 * math.cos(0.031 * k)])
        y = float(np.sin(3 * u[0]) * u[1] + 0.3 * rng.standard_normal())
        kx = se_kernel(X, u[None, :], length_scale=ell, signal_var=sf2)[:, 0]
        J = np.linalg.solve(K, kx)                          # eq 63
        B = max(sf2 - J @ kx, 0.0)
        if white_noise or prev is None:
            z, h, R = y - m + m * J.sum(), J, sn2 + B
        else:
            y_prev, J_prev, B_prev = prev
            h = J - psi * J_prev                            # H' = J_k - psi J_(k-1)
            R = sn2 * (1 - psi ** 2) + B + psi ** 2 * B_prev  # R' = sigma_w^2 + B_k + psi^2 B_(k-1)
            z = (y - m) - psi * (y_prev - m) + m * h.sum()  # y' about the prior mean
        prev = (y, J, B)
        kf.update(np.array([[z]]), R=np.array([[R]]), H=h[None, :])
        filt.update(u, y, t)
        np.testing.assert_allclose(filt.kf.x, kf.x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(filt.kf.P, kf.P, rtol=0, atol=1e-10)
    assert filt.n_updates == 150
    assert filt.psi == (0.0 if white_noise else pytest.approx(math.exp(-dt / tau), rel=1e-12))
    # the posterior really moved away from the prior
    assert np.abs(filt.kf.x - m).max() > 0.1 and np.trace(filt.kf.P) < 0.5 * np.trace(K)


def test_update_scalar_equals_filterpy_on_random_covariance():
    rng = np.random.default_rng(0)
    s = 40
    A = rng.standard_normal((s, s))
    P = A @ A.T / s + np.eye(s)
    P = 0.5 * (P + P.T)
    x = rng.standard_normal((s, 1))
    filt = RGPCFilter(regular_grid(s, 1), symmetrize_every=0)
    filt.reset()
    filt.kf.P, filt.kf.x = P.copy(), x.copy()
    kf = KalmanFilter(dim_x=s, dim_z=1)
    kf.P, kf.x = P.copy(), x.copy()
    for _ in range(20):
        h, z, R = rng.standard_normal(s), rng.standard_normal(), 0.1 + rng.random()
        filt.update_scalar(z, h, R)
        kf.update(np.array([[z]]), R=np.array([[R]]), H=h[None, :])
    np.testing.assert_allclose(filt.kf.x, kf.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(filt.kf.P, kf.P, rtol=0, atol=1e-10)
    np.testing.assert_allclose(filt.kf.K, kf.K, rtol=0, atol=1e-10)
    # symmetric to rounding: -w_i w_j == -w_j w_i, but OpenBLAS's dger kernels (FMA, chosen per CPU) may round
    # the two halves differently, so exact symmetry is restored by symmetrize_every (below)
    assert np.abs(filt.kf.P - filt.kf.P.T).max() <= 1e-14 * np.abs(filt.kf.P).max()
    # a P set from outside with rounding asymmetry is symmetrised every symmetrize_every updates
    filt = RGPCFilter(regular_grid(s, 1), symmetrize_every=5)
    filt.reset()
    filt.kf.P = P + 1e-9 * np.triu(np.ones((s, s)), 1)
    for _ in range(5):
        filt.update_scalar(1.0, rng.standard_normal(s), 1.0)
    assert np.array_equal(filt.kf.P, filt.kf.P.T)


@pytest.mark.parametrize("white_noise", [True, False], ids=["RGP", "RGP-C"])
def test_rank_one_update_agrees_with_filterpys_own_predict_and_update(white_noise):
    """kalman_update = "filterpy" (filterpy's KalmanFilter.predict and
    update, the reference form) and the default rank-one update give the
    same posterior over a realistic run: a 7 x 7 basis, a query point
    moving slowly through the space at 40 Hz, AR(1) noise (psi = 0.97)."""
    X = regular_grid(7, 2)
    dt, psi, noise_var = 0.025, 0.97, 0.02
    tau = -dt / math.log(psi)
    filters = {form: RGPCFilter(X, [0.25, 0.3], 1.2, noise_var, tau, dt, prior_mean=1.0, white_noise=white_noise,
                                kalman_update=form) for form in ("rank_one", "filterpy")}
    for filt in filters.values():
        filt.reset()
    noise = ar1_noise(np.random.default_rng(5), 800, noise_var, psi)
    for k in range(800):
        t = k * dt
        u = np.array([0.5 + 0.45 * math.sin(0.2 * t), 0.5 + 0.45 * math.sin(0.13 * t + 1.0)])
        y = 1.0 + math.sin(3.0 * u[0]) * math.cos(2.0 * u[1]) + noise[k]
        for filt in filters.values():
            filt.update(u, y, t)
    fast, ref = filters["rank_one"], filters["filterpy"]
    assert fast.n_updates == ref.n_updates == 800 and fast.psi == ref.psi
    np.testing.assert_allclose(fast.kf.x, ref.kf.x, rtol=0, atol=1e-10)  # measured: 4e-12
    np.testing.assert_allclose(fast.kf.P, ref.kf.P, rtol=0, atol=1e-10)  # measured: 2e-13
    for name in ("H", "R", "z", "y", "S", "K"):  # the last step's measurement model and gain, as filterpy left them
        np.testing.assert_allclose(getattr(fast.kf, name), getattr(ref.kf, name), rtol=1e-9, atol=1e-12)
    assert np.trace(ref.kf.P) < 0.5 * np.trace(se_kernel(X, X, length_scale=[0.25, 0.3], signal_var=1.2))
    # filterpy's own update ran: its prior and posterior copies and its likelihood of the last measurement
    assert ref.kf.x_post is not None and ref.kf.P_prior is not None and fast.kf.x_post is None
    S, innovation = float(ref.kf.S[0, 0]), float(ref.kf.y[0, 0])
    assert ref.kf.log_likelihood == pytest.approx(-0.5 * (math.log(2 * math.pi * S) + innovation ** 2 / S))


def test_kalman_update_is_a_setting_of_the_rgp_adapter():
    """The adapter's filters (also the one rebuilt after a hyper_window fit)
    take the setting; fed the same observations, both forms give the same
    posterior (open loop: in closed loop a rounding difference may flip a
    tie of eq 80 and the paths part)."""
    adapters = {form: make_adapter("rgp", ["a"], [0.0], [1.0], points_per_dim=9, min_time=1e9, hyper_window=5.0,
                                   hyper_max_points=40, kalman_update=form) for form in ("filterpy", "rank_one")}
    noise = ar1_noise(np.random.default_rng(2), 400, 0.001, 0.9)
    for ad in adapters.values():
        ad.reset([0.5])
        for k in range(400):
            p = np.array([0.5 + 0.45 * math.sin(0.02 * k)])
            ad.observe(0.05 * (k + 1), p, (p[0] - 0.3) ** 2 + noise[k])
    ad, ref = adapters["filterpy"], adapters["rank_one"]
    assert ad.hyper is not None and ad.filter.kalman_update == "filterpy" and ref.filter.kalman_update == "rank_one"
    assert ad.filter.kf.x_post is not None and ref.filter.kf.x_post is None
    np.testing.assert_allclose(ad.mean, ref.mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ad.covariance, ref.covariance, rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match="kalman_update: expected one of 'rank_one', 'filterpy', got 'joseph'"):
        make_adapter("rgp", ["a"], [0.0], [1.0], kalman_update="joseph")


def _basis_rms(seed, white_noise, dt=0.05, psi=0.97, noise_var=0.1, duration=80.0):
    """A static 1D function observed through AR(1) noise while the query point
    sweeps slowly (0.0125 scaled units/s) across the space once."""
    X = regular_grid(21, 1)
    f = lambda u: 1.0 + 0.8 * np.sin(4 * u) + 0.5 * u  # noqa: E731
    tau = -dt / math.log(psi)
    filt = RGPCFilter(X, 0.2, 1.0, noise_var, tau, dt, prior_mean=1.0, white_noise=white_noise)
    filt.reset()
    n = int(duration / dt)
    noise = ar1_noise(np.random.default_rng(seed), n, noise_var, psi)
    for k in range(n):
        u = k / n
        filt.update(np.array([u]), f(u) + noise[k], k * dt)
    return float(np.sqrt(np.mean((filt.mean - f(X[:, 0])) ** 2)))


@pytest.mark.slow
def test_rgpc_beats_rgp_under_colored_noise():
    assert math.exp(-0.05 / (-0.05 / math.log(0.97))) == pytest.approx(0.97)  # psi = exp(-dt / tau)
    assert _basis_rms(0, white_noise=False) < _basis_rms(0, white_noise=True)
    seeds = range(1, 11)
    rgpc = np.array([_basis_rms(s, white_noise=False) for s in seeds])
    rgp = np.array([_basis_rms(s, white_noise=True) for s in seeds])
    assert rgpc.mean() < 0.92 * rgp.mean()
    assert (rgpc < rgp).sum() >= 8


def test_filter_predict_is_eqs_64_65_and_interpolates_basis():
    X = regular_grid(11, 1)
    filt = RGPCFilter(X, 0.25, 2.0, 0.01, 1.0, 0.1, prior_mean=3.0)
    filt.reset()
    J, B = filt.interpolate(X[4])
    assert B < 1e-6  # a basis vector is (nearly) determined by f(X)
    mean, var = filt.predict(np.array([0.37]))
    assert mean == pytest.approx(3.0) and var == pytest.approx(2.0, rel=1e-6)  # prior
    for k in range(50):
        filt.update(np.array([0.37]), 4.0, 0.1 * k)
    mean, var = filt.predict(np.array([0.37]))
    assert mean == pytest.approx(4.0, abs=0.05) and var < 0.05
    # at a basis vector, eqs 64-65 give back the state's own mean and variance
    mean4, var4 = filt.predict(X[4])
    assert mean4 == pytest.approx(filt.mean[4], abs=1e-3) and var4 == pytest.approx(filt.variance[4], abs=1e-3)
    assert filt.mean[4] > 3.3 and filt.mean[0] < filt.mean[4]


# -- eqs 87-90 -----------------------------------------------------------------

def test_eq90_monte_carlo_matches_independent_marginals_only_when_uncorrelated():
    rng = np.random.default_rng(1)
    r = 12
    mean = rng.normal(0.0, 0.3, r)
    var = rng.uniform(0.05, 0.3, r)
    for sense in ("max", "min"):
        E_mc, V_mc = optimum_moments_mc(mean, np.diag(var), sense, n_draws=200_000, rng=0)
        E_in, V_in = optimum_moments_independent(mean, var, sense)
        assert E_mc == pytest.approx(E_in, abs=4 * math.sqrt(V_mc / 200_000) + 1e-3)
        assert V_mc == pytest.approx(V_in, rel=0.03)
    # strongly correlated equal-mean values: the maximum is about one value
    sigma2, rho = 0.2, 0.99
    cov = sigma2 * (rho * np.ones((r, r)) + (1 - rho) * np.eye(r))
    E_mc, V_mc = optimum_moments_mc(np.zeros(r), cov, "max", n_draws=100_000, rng=0)
    E_in, V_in = optimum_moments_independent(np.zeros(r), np.diag(cov), "max")
    assert V_mc == pytest.approx(sigma2, rel=0.1)
    assert V_mc > 2.5 * V_in and E_in > 3 * E_mc


def test_independent_marginals_of_one_normal_are_its_moments():
    E, V = optimum_moments_independent([1.5], [0.04], "min")
    assert E == pytest.approx(1.5, abs=1e-6) and V == pytest.approx(0.04, rel=1e-4)


# -- RGP-C adaptation -----------------------------------------------------------

def quadratic_1d(p):
    """Known index on [-5, 15] with its minimum 2 at 7 (scaled 0.6, basis point 12 of 21)."""
    return 2.0 + 6.0 * ((p[0] + 5.0) / 20.0 - 0.6) ** 2


@pytest.mark.slow
def test_reduction_keeps_the_true_optimum_over_seeds():
    """Eqs 81-83 at k_conf = 1.96 keep the basis point of the true optimum in
    nearly every run (allowing the binomial spread of a 5 % error rate), while
    rejecting most of the space; the plain RGP, blind to the noise
    correlation, is overconfident and rejects the optimum far more often."""
    dt, psi, noise_var = 0.2, 0.97, 0.1
    tau = -dt / math.log(psi)
    i_opt = 12
    settings = dict(points_per_dim=21, length_scale=0.3, signal_var=1.0, noise_var=noise_var, tau=tau,
                    k_conf=1.96, min_time=1e9)  # no convergence: test the reduction alone
    n_seeds = 50
    kept, fraction = [], []
    for seed in range(n_seeds):
        ad = RGPAdapter(["theta"], [-5.0], [15.0], "min", dt, **settings)
        assert ad.basis[i_opt, 0] == pytest.approx(7.0)
        run_closed_loop(ad, quadratic_1d, [-3.0], 150.0, dt, noise_var, psi, seed)
        kept.append(bool(ad.reduced_mask[i_opt]))
        fraction.append(ad.reduced_mask.mean())
    alpha = 2 * (1 - scipy.stats.norm.cdf(1.96))
    allowed = scipy.stats.binom.ppf(0.999, n_seeds, alpha)
    assert n_seeds - sum(kept) <= allowed
    assert np.mean(fraction) < 0.6  # the space really was reduced
    plain_lost = 0
    for seed in range(10):
        ad = RGPAdapter(["theta"], [-5.0], [15.0], "min", dt, white_noise=True, **settings)
        run_closed_loop(ad, quadratic_1d, [-3.0], 150.0, dt, noise_var, psi, seed)
        plain_lost += not ad.reduced_mask[i_opt]
    assert plain_lost >= 3


@pytest.mark.parametrize("sense", ["min", "max"])
def test_rgp_adapter_converges_near_the_optimum(sense):
    dt, psi = 0.1, 0.95
    sign = 1.0 if sense == "min" else -1.0
    f = lambda p: sign * (quadratic_1d(p) - 2.0) + 3.0  # noqa: E731  (min 3 or max 3 at 7)
    ad = RGPAdapter(["theta"], [-5.0], [15.0], sense, dt, length_scale=0.3, noise_var=0.01,
                    tau=-dt / math.log(psi), eps_R=0.02)
    proposals = run_closed_loop(ad, f, [12.0], 600.0, dt, 0.01, psi, seed=4)
    assert ad.converged and ad.t_converged < 600.0
    assert abs(ad.best()[0] - 7.0) <= 2.0  # within two grid spacings (1 unit each)
    assert ad.reduced_mask.sum() < 21
    assert ad.reduced_mask[np.argmin(np.abs(ad.basis[:, 0] - ad.best()[0]))]
    # rate limit and bounds while exploring
    steps = np.abs(np.diff(proposals[:, 0])) / 20.0
    assert steps.max() <= ad.max_rate * dt + 1e-12
    assert proposals.min() >= -5.0 and proposals.max() <= 15.0
    # after convergence: best() and stays there
    assert np.array_equal(ad.propose(1e4), ad.best())
    E, V = ad.optimum_moments("mc")
    assert 0 < V < 0.05 and abs(E - 3.0) < 0.3
    assert V == ad.optimum_variance()  # cached, seeded


def test_rgp_adapter_explores_in_2d_and_reset_clears_state():
    dt = 0.1
    f = lambda p: (p[0] - 0.3) ** 2 + (p[1] - 0.7) ** 2  # noqa: E731
    ad = RGPAdapter(["a", "b"], [0.0, 0.0], [1.0, 1.0], "min", dt, points_per_dim=9, length_scale=0.3,
                    noise_var=0.001, tau=0.5, prior_mean=0.5, max_rate=0.1, min_time=1e9)
    proposals = run_closed_loop(ad, f, [0.9, 0.1], 120.0, dt, 0.001, 0.8, seed=0)
    assert ad.s == 81
    # eq 80 with prediction variance spreads the visits over the square
    assert np.ptp(proposals[:, 0]) > 0.7 and np.ptp(proposals[:, 1]) > 0.7
    assert ad.reduced_mask.mean() < 0.7
    assert np.linalg.norm(ad.best() - [0.3, 0.7]) < 0.2
    ad.reset([0.5, 0.5])
    assert ad.reduced_mask.all() and not ad.converged and ad.filter.n_updates == 0
    np.testing.assert_array_equal(ad.mean, 0.5)
    np.testing.assert_allclose(np.diag(ad.covariance), 1.0)


def test_rgp_adapter_first_observation_sets_prior_mean():
    ad = RGPAdapter(["a"], [0.0], [1.0], "max", 0.1, points_per_dim=5)
    ad.reset([0.5])
    ad.observe(0.1, ad.propose(0.0), 42.0)
    assert ad.filter.prior_mean == 42.0
    assert ad.mean.min() > 41.0


def test_average_window_feeds_the_filter_block_means():
    """With average_window the filter sees one observation per block: the
    mean J_inst of the block at the block's mean scaled parameters, at the
    block's end; the same as feeding those means to the filter directly."""
    dt, W = 0.1, 0.5
    ad = RGPAdapter(["a"], [0.0], [2.0], "max", dt, points_per_dim=7, length_scale=0.4, noise_var=0.01, tau=0.3,
                    average_window=W, min_time=1e9)
    ref = RGPCFilter(ad.X, 0.4, 1.0, 0.01, 0.3, dt)
    ad.reset([0.2])
    ref.reset()
    blocks, block = [], []
    for k in range(1, 41):
        t = k * dt
        p = ad.propose(t - dt)
        J = 1.0 + p[0] + 0.3 * math.sin(k)
        ad.observe(t, p, J)
        block.append((p[0] / 2.0, J))
        if k % 5 == 0:  # blocks of W / dt = 5 samples
            blocks.append((t, np.mean([b[0] for b in block]), np.mean([b[1] for b in block])))
            block = []
    assert ad.n_observations == ad.filter.n_updates == len(blocks) == 8
    assert ad.filter.prior_mean == pytest.approx(blocks[0][2])  # the first block mean, not the first sample
    ref.prior_mean = blocks[0][2]
    ref.reset()
    for t, u, J in blocks:
        ref.update([u], J, t)
    np.testing.assert_allclose(ad.filter.kf.x, ref.kf.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ad.filter.kf.P, ref.kf.P, rtol=0, atol=1e-12)
    assert ad.filter.psi == pytest.approx(math.exp(-W / 0.3))


@pytest.mark.slow
def test_lap_averaging_removes_a_periodic_scatter():
    """J_inst = f(p) + a lap-periodic term (std 0.4, as the crosswind power
    factor) + a little white noise.  RGP-C on every sample with an AR(1)
    model of the scatter learns f slowly; on lap means (average_window = the
    lap) the periodic term cancels, f is learnt far better, the space is
    reduced further, and the true optimum is kept."""
    dt, lap, duration = 0.1, 3.0, 400.0
    f = lambda p: 1.45 - 0.3 * (p[0] - 0.7) ** 2  # noqa: E731  (max 1.45 at 0.7)
    lap_term = lambda t: 0.45 * math.sin(2 * math.pi * t / lap) + 0.3 * math.sin(4 * math.pi * t / lap + 1.0)  # noqa: E731
    common = dict(points_per_dim=11, length_scale=0.3, signal_var=0.01, max_rate=0.02, min_time=1e9)
    results = {}
    for label, settings in [("sample", dict(noise_var=0.16, tau=0.3)),
                            ("lap", dict(noise_var=1e-4, tau=1.0, average_window=lap))]:
        errors, fractions, kept = [], [], []
        for seed in range(3):
            rng = np.random.default_rng(seed)
            ad = RGPAdapter(["a"], [0.0], [1.0], "max", dt, **common, **settings)
            ad.reset([0.1])
            for k in range(int(round(duration / dt))):
                t = k * dt
                p = ad.propose(t)
                ad.observe(t + dt, p, f(p) + lap_term(t + dt) + 0.01 * rng.standard_normal())
            truth = np.array([f(x) for x in ad.basis])
            errors.append(np.sqrt(np.mean((ad.mean - truth) ** 2)))
            fractions.append(ad.reduced_mask.mean())
            kept.append(bool(ad.reduced_mask[7]))  # basis point 0.7
        results[label] = (np.mean(errors), np.mean(fractions), all(kept))
    assert results["lap"][0] < 0.5 * results["sample"][0]   # measured 0.005 against 0.022
    assert results["lap"][1] < 0.5 <= results["sample"][1]   # measured 27 % against 100 %
    assert results["lap"][2] and results["sample"][2]


# -- hyperparameters --------------------------------------------------------------

def test_fit_hyperparameters_with_colored_noise():
    """The marginal likelihood with the AR(1) noise covariance recovers the
    noise variance; the white-noise likelihood explains part of the colored
    noise as structure and underestimates it."""
    n, dt, psi, noise_var = 200, 0.25, 0.9, 0.1
    tau = -dt / math.log(psi)
    times = dt * np.arange(n)
    U = (0.5 + 0.5 * np.sin(2 * np.pi * times / 20.0))[:, None]
    err_colored, err_white = [], []
    for seed in range(2):
        y = 2.0 + np.sin(6.0 * U[:, 0]) + ar1_noise(np.random.default_rng(seed), n, noise_var, psi)
        colored = fit_hyperparameters(U, y, times=times, tau=tau, restarts=1)
        white = fit_hyperparameters(U, y, restarts=1)
        assert 0.15 < colored["length_scale"][0] < 0.5
        assert colored["noise_var"] == pytest.approx(noise_var, rel=0.25)
        err_colored.append(abs(math.log(colored["noise_var"] / noise_var)))
        err_white.append(abs(math.log(white["noise_var"] / noise_var)))
    assert np.mean(err_colored) < np.mean(err_white)


def test_rgp_adapter_fits_hyperparameters_from_a_window():
    dt, psi = 0.1, 0.9
    ad = RGPAdapter(["a"], [0.0], [1.0], "min", dt, hyper_window=20.0, noise_var=1.0, length_scale=0.05,
                    tau=-dt / math.log(psi), min_time=1e9, hyper_max_points=150)
    run_closed_loop(ad, lambda p: 2 + 4 * (p[0] - 0.6) ** 2, [0.1], 40.0, dt, 0.02, psi, seed=1)
    assert ad.hyper is not None
    assert ad.filter.noise_var == ad.hyper["noise_var"] < 0.2  # the wrong starting noise_var = 1 was corrected
    assert ad.filter.n_updates == 400  # the window was replayed through the new filter


# -- extremum seeking -------------------------------------------------------------------

ES_CASES = [
    ("min", 1, lambda p: (p[0] - 2.0) ** 2 + 1.0, [0.0], [5.0], [4.0], [2.0], [5.0]),
    ("max", 1, lambda p: 5.0 - (p[0] - 2.0) ** 2, [0.0], [5.0], [0.5], [2.0], [5.0]),
    ("min", 2, lambda p: (p[0] - 1.0) ** 2 + 2 * (p[1] + 0.5) ** 2 + 1.0, [-2.0, -2.0], [3.0, 2.0], [2.5, 1.0],
     [1.0, -0.5], [10.0, 14.0]),
    ("max", 2, lambda p: 4.0 - (p[0] - 1.0) ** 2 - 2 * (p[1] + 0.5) ** 2, [-2.0, -2.0], [3.0, 2.0], [-1.5, 1.5],
     [1.0, -0.5], [10.0, 14.0]),
]


@pytest.mark.parametrize("sense,d,f,lo,hi,p0,p_opt,omega", ES_CASES, ids=["1D-min", "1D-max", "2D-min", "2D-max"])
def test_extremum_seeking_converges_on_a_quadratic(sense, d, f, lo, hi, p0, p_opt, omega):
    dt = 0.01
    es = ExtremumSeeking([f"p{i}" for i in range(d)], lo, hi, sense, dt, gain=0.5, omega=omega,
                         eps_es=2e-3, window=5.0)
    run_closed_loop(es, f, p0, 200.0, dt, noise_var=1e-4, seed=2)
    assert es.converged and es.t_converged < 200.0
    rng_ = np.array(hi) - np.array(lo)
    assert np.all(np.abs(es.best() - p_opt) <= 0.01 * rng_)
    assert es.derivative_norm <= 2e-3
    assert es.reduced_mask is None
    # dither stopped: propose returns p_hat and stays
    assert np.array_equal(es.propose(1e3), es.best()) and np.array_equal(es.propose(1e3 + 0.37), es.best())
    assert 0 < es.optimum_variance() < 1e-3


def test_extremum_seeking_dithers_inside_bounds_and_projects():
    dt = 0.01
    es = ExtremumSeeking(["p"], [0.0], [1.0], "min", dt, amplitude=0.1, omega=[5.0], gain=0.5, eps_es=1e-6)
    proposals = run_closed_loop(es, lambda p: -p[0], [0.95], 30.0, dt)  # optimum on the upper bound
    assert proposals.max() <= 1.0 and proposals.min() >= 0.0
    assert es.p_hat[0] == 1.0  # projected onto the bound
    assert not es.converged


@pytest.mark.parametrize("omega,why", [([1.0, 1.0], "w_1 = w_2"), ([1.0, 2.0], "2 w_1 = w_2"),
                                       ([1.0, 1.5, 2.5], "w_1 + w_2 = w_3"), ([1.0, 1.01], "w_1 = w_2")])
def test_extremum_seeking_refuses_resonant_frequencies(omega, why):
    names = [f"p{i}" for i in range(len(omega))]
    with pytest.raises(ValueError, match="omega") as info:
        ExtremumSeeking(names, [0] * len(omega), [1] * len(omega), omega=omega)
    assert why in str(info.value)


def test_extremum_seeking_default_frequencies_are_distinct():
    for d in range(1, 7):
        es = ExtremumSeeking([f"p{i}" for i in range(d)], [0] * d, [1] * d)
        assert len(set(np.round(es.omega, 9))) == d


# -- entropy DoE ------------------------------------------------------------------------

def test_entropy_falls_only_near_visited_points():
    dt = 0.05
    doe = EntropyDoE(["p"], [0.0], [10.0], "min", dt, points_per_dim=21, K=1.0, K_ent=0.005, eps=1e-3,
                     reject_after=1e9, min_time=1e9)
    doe.reset([2.0])
    for k in range(100):  # 5 s at p = 2 (scaled 0.2, grid point 4)
        doe.observe((k + 1) * dt, [2.0], 1.0)
    d = np.abs(doe.X[:, 0] - 0.2)
    assert doe.H[4] < 0.02
    assert np.all(doe.H[d >= 0.5] > 0.9)
    assert np.all(np.diff(doe.H[4:]) >= 0)  # monotone in distance
    expected_far = math.exp(-5.0 * (1 - math.exp(-0.005 / (0.8 + 1e-3))))  # eq 55 at d = 0.8
    assert doe.H[-1] == pytest.approx(expected_far, rel=1e-3)


@pytest.mark.parametrize("sense", ["min", "max"])
def test_entropy_doe_finds_the_optimum(sense):
    dt = 0.05
    sign = 1.0 if sense == "min" else -1.0
    f = lambda p: sign * (0.5 * (p[0] - 3.0) ** 2 + 0.5 * (p[1] - 6.0) ** 2)  # noqa: E731
    doe = EntropyDoE(["a", "b"], [0.0, 0.0], [10.0, 10.0], sense, dt, points_per_dim=11, K_rej=0.5)
    proposals = run_closed_loop(doe, f, [9.0, 1.0], 200.0, dt, noise_var=0.01, seed=0)
    assert doe.converged
    assert np.linalg.norm(doe.best() - [3.0, 6.0]) <= 1.0 + 1e-9
    assert doe.reduced_mask.sum() < 0.2 * doe.s
    assert np.ptp(proposals[:, 0]) > 3 and np.ptp(proposals[:, 1]) > 3  # it explored
    assert np.isfinite(doe.optimum_variance()) and doe.optimum_variance() >= 0
    assert np.array_equal(doe.propose(1e4), doe.best())


def test_entropy_doe_rls_matches_least_squares():
    doe = EntropyDoE(["a"], [0.0], [1.0], "min", 0.05, rls_v0=1e8, reject_after=1e9, min_time=1e9)
    doe.reset([0.5])
    rng = np.random.default_rng(0)
    U = rng.uniform(0, 1, 60)
    y = 1.0 + 2.0 * U - 3.0 * U ** 2 + 0.01 * rng.standard_normal(60)
    for k, (u, j) in enumerate(zip(U, y)):
        doe.observe(0.05 * (k + 1), [u], j)
    Phi = doe.regressors(U[:, None])
    beta = np.linalg.lstsq(Phi, y, rcond=None)[0]
    np.testing.assert_allclose(doe.beta, beta, atol=1e-4)


# -- interface and settings ----------------------------------------------------------------

def test_every_strategy_is_an_adapter():
    for kind in STRATEGIES:
        ad = make_adapter(kind, ["a", "b"], [0, 0], [1, 2], sense="max", dt=0.05)
        assert isinstance(ad, Adapter)
        ad.reset([0.5, 1.0])
        p = ad.propose(0.0)
        assert p.shape == (2,) and np.all(p >= [0, 0]) and np.all(p <= [1, 2])
        ad.observe(0.05, p, 1.0)
        assert ad.best().shape == (2,)
        mask = ad.reduced_mask
        assert mask is None if kind == "extremum_seeking" else mask.dtype == bool


@pytest.mark.parametrize("cls,kwargs,setting", [
    (RGPAdapter, dict(lower=[1.0], upper=[1.0]), "lower/upper"),
    (RGPAdapter, dict(lower=[2.0], upper=[1.0]), "lower/upper"),
    (ExtremumSeeking, dict(lower=[0.0, 0.0], upper=[1.0]), "lower"),
    (EntropyDoE, dict(sense="best"), "sense"),
    (RGPAdapter, dict(dt=0.0), "dt"),
    (RGPAdapter, dict(tau=-1.0), "tau"),
    (RGPAdapter, dict(length_scale=0.0), "length_scale"),
    (RGPAdapter, dict(max_rate=0.0), "max_rate"),
    (RGPAdapter, dict(k_conf=0.0), "k_conf"),
    (RGPAdapter, dict(points_per_dim=1), "points_per_dim"),
    (RGPAdapter, dict(points_per_dim=2.5), "points_per_dim"),
    (RGPAdapter, dict(n_draws=3), "n_draws"),
    (RGPAdapter, dict(average_window=0.0), "average_window"),
    (RGPAdapter, dict(noise_var=float("nan")), "noise_var"),
    (ExtremumSeeking, dict(gain=-1.0), "gain"),
    (ExtremumSeeking, dict(omega_h=0.0), "omega_h"),
    (ExtremumSeeking, dict(window=0.0), "window"),
    (ExtremumSeeking, dict(amplitude=0.6), "amplitude"),
    (ExtremumSeeking, dict(omega=[1.0, 2.0]), "omega"),
    (EntropyDoE, dict(K=100.0, dt=0.05), "K"),
    (EntropyDoE, dict(K_ent=0.0), "K_ent"),
    (EntropyDoE, dict(tau_f=0.0), "tau_f"),
    (EntropyDoE, dict(K_rej=-0.1), "K_rej"),
    (EntropyDoE, dict(min_fraction=1.0), "min_fraction"),
    (EntropyDoE, dict(regressors="cubic"), "regressors"),
])
def test_bad_settings_raise_value_error_naming_the_setting(cls, kwargs, setting):
    args = dict(names=["a"], lower=[0.0], upper=[1.0])
    args.update(kwargs)
    with pytest.raises(ValueError) as info:
        cls(**args)
    assert str(info.value).startswith(setting), str(info.value)


def test_basis_too_large_for_memory_is_refused_with_its_size():
    with pytest.raises(ValueError, match=r"points_per_dim: 250000 basis points .* 466 GiB"):
        RGPAdapter(["a", "b"], [0, 0], [1, 1], points_per_dim=500)
    with pytest.raises(ValueError, match=r"points_per_dim: 441 .*memory_limit"):
        RGPAdapter(["a", "b"], [0, 0], [1, 1], points_per_dim=21, memory_limit=1e6)
    RGPAdapter(["a", "b"], [0, 0], [1, 1], points_per_dim=21, memory_limit=2e6)  # 441^2 x 8 = 1.56 MB fits


def test_make_adapter_rejects_unknown_strategy_and_setting():
    with pytest.raises(ValueError, match="strategy"):
        make_adapter("bayes", ["a"], [0], [1])
    with pytest.raises(ValueError, match="K_sell: not a setting of rgp"):
        make_adapter("rgp", ["a"], [0], [1], K_sell=1.0)


def test_p0_outside_bounds_and_time_going_backwards_are_refused():
    ad = RGPAdapter(["a"], [0.0], [1.0], "min", 0.1, points_per_dim=5)
    with pytest.raises(ValueError, match="p0: a = 2 lies outside"):
        ad.reset([2.0])
    ad.reset([0.5])
    ad.observe(1.0, [0.5], 1.0)
    with pytest.raises(ValueError, match="^t:"):
        ad.observe(1.0, [0.5], 1.0)
    with pytest.raises(ValueError, match="J_inst"):
        ad.observe(2.0, [0.5], float("nan"))


def test_a_p_c_other_than_the_proposed_point_is_still_checked():
    ad = RGPAdapter(["a", "T"], [0.0, 3.0], [1.0, 15.0], "max", 0.1, points_per_dim=5, log_scale=["T"])
    ad.reset([0.5, 5.0])
    p = ad.propose(0.0).tolist()
    with pytest.raises(ValueError, match="p_c: values must be finite"):
        ad.observe(0.1, [float("nan"), p[1]], 1.0)
    with pytest.raises(ValueError, match=r"p_c: expected 2 values \(a, T\), got shape \(1,\)"):
        ad.observe(0.1, p[:1], 1.0)
    ad.observe(0.1, p, 1.0)  # the point it proposed, and the clock did not move on for the refused ones
    assert ad.t_last == 0.1


def test_the_per_step_floats_and_the_remembered_target_give_the_array_methods_values_bit_for_bit():
    space = RGPAdapter(["a", "T"], [5.0, 3.0], [25.0, 15.0], "max", 0.1, log_scale=["T"]).space
    rng = np.random.default_rng(3)
    U = rng.random((20000, 2))  # numpy's exp and log round otherwise than math's in about 5 % and 0.03 % of these
    assert [space.point_from_unit(u) for u in U.tolist()] == space.from_unit(U).tolist()
    P = rng.uniform([4.0, 2.5], [26.0, 16.0], (20000, 2))  # some outside the bounds: clipped
    assert [list(space.point_to_unit(p)) for p in P.tolist()] == space.to_unit(
        np.clip(P, space.lower, space.upper)).tolist()
    assert list(space.point_to_unit(P[0].tolist())) == space.to_unit(space.check_point(P[0], clip=True)).tolist()

    class SelectingAlways(RGPAdapter):  # eq 80 computed every time it is due, as if nothing were remembered
        def _select(self, t):
            self._selected_for = None
            super()._select(t)

    def run(hand_back_array, cls=RGPAdapter):
        ad = cls(["a", "T"], [5.0, 3.0], [25.0, 15.0], "max", 0.025, points_per_dim=9, log_scale=["T"],
                 length_scale=0.3, signal_var=0.02, noise_var=1e-3, average_window=0.5, max_rate=0.1,
                 select_every=0.4, eps_R=1e-6, guard_hold=0.3)
        ad.reset([10.0, 10.0])
        noise = np.random.default_rng(0).normal(0.0, 0.02, 2000)
        proposed = []
        for k in range(2000):
            p = ad.propose(k * 0.025).tolist()
            proposed.append(p)
            u = ad.space.to_unit(p)
            if k % 150 == 149:  # a guard now and then: retreats, and grid points left out
                ad.avoid((k + 1) * 0.025)
            J = 1.0 - (u[0] - 0.8) ** 2 - (u[1] - 0.3) ** 2 + noise[k]
            ad.observe((k + 1) * 0.025, np.array(p) if hand_back_array else p, J)
        return proposed, ad.mean, ad.guard_events

    proposed, mean, guards = run(False)
    checked, checked_mean, _ = run(True)
    always, always_mean, _ = run(False, SelectingAlways)
    assert len({tuple(p) for p in proposed}) > 100 and guards > 5  # it moved, and retreated
    assert proposed == checked == always
    assert np.array_equal(mean, checked_mean) and np.array_equal(mean, always_mean)


def test_the_moves_planned_ahead_are_the_path_stepped_one_at_a_time_bit_for_bit():
    """An adapter on an episode's clock (t = k dt) plans its moves and maps
    their points in runs; the path, the values handed to the controller and
    the scaled points it observes are those of an adapter that plans
    nothing, guards and reselections included."""
    runs = []

    class Unplanned(RGPAdapter):
        def _plan(self, t, u, target):
            self._moves = {}

    def run(cls, propose_values):
        ad = cls(["a", "T"], [5.0, 3.0], [25.0, 15.0], "max", 0.025, points_per_dim=9, log_scale=["T"],
                 length_scale=0.3, signal_var=0.02, noise_var=1e-3, average_window=0.5, max_rate=0.1,
                 select_every=0.4, eps_R=1e-6, guard_hold=0.3)
        ad.reset([10.0, 10.0])
        mapped = ad.space.map_ahead
        ad.space.map_ahead = lambda points: (runs.append(len(points)), mapped(points))
        noise = np.random.default_rng(0).normal(0.0, 0.02, 2000)
        proposed = []
        for k in range(2000):
            p = ad.propose_values(k * 0.025) if propose_values else ad.propose(k * 0.025).tolist()
            proposed.append(list(p))
            u = ad.space.to_unit(p)
            if k % 150 == 149:
                ad.avoid((k + 1) * 0.025)
            ad.observe((k + 1) * 0.025, p, 1.0 - (u[0] - 0.8) ** 2 - (u[1] - 0.3) ** 2 + noise[k])
        return proposed, ad.mean, ad.guard_events

    planned, planned_mean, guards = run(RGPAdapter, True)
    planned_runs = list(runs)
    unplanned, unplanned_mean, _ = run(Unplanned, False)
    assert guards > 5 and len({tuple(p) for p in planned}) > 100
    assert sum(planned_runs) > 1000 and len(planned_runs) < sum(planned_runs) / 5  # runs of points, not one each
    assert planned == unplanned and np.array_equal(planned_mean, unplanned_mean)


def test_points_mapped_ahead_have_the_values_of_one_point_at_a_time():
    space = RGPAdapter(["a", "T"], [5.0, 3.0], [25.0, 15.0], "max", 0.1, log_scale=["T"]).space
    fresh = RGPAdapter(["a", "T"], [5.0, 3.0], [25.0, 15.0], "max", 0.1, log_scale=["T"]).space
    U = [tuple(u) for u in np.random.default_rng(4).random((5000, 2)).tolist()]
    space.map_ahead(U)
    si = [space.point_from_unit(u) for u in U]
    assert si == [fresh.point_from_unit(u) for u in U] == space.from_unit(np.array(U)).tolist()
    assert [space.point_to_unit(p) for p in si] == [fresh.point_to_unit(p) for p in si]
    assert space.point_from_unit((0.5, 0.25)) == fresh.point_from_unit((0.5, 0.25))  # not mapped: computed


def test_filters_of_the_same_settings_share_one_prior_and_keep_their_own_posterior():
    X = regular_grid(7, 2)
    first = RGPCFilter(X, length_scale=0.3, signal_var=0.5, noise_var=0.01)
    first.reset()
    prior = first.kf.P.copy()
    first.update([0.4, 0.6], 1.0, 0.1)
    second = RGPCFilter(X, length_scale=0.3, signal_var=0.5, noise_var=0.01)
    second.reset()
    assert second.L is first.L and not second.L.flags.writeable
    assert np.array_equal(second.kf.P, prior) and not np.array_equal(first.kf.P, prior)
    K = se_kernel(X, X, length_scale=0.3, signal_var=0.5)
    assert np.array_equal(second.kf.P, 0.5 * (K + K.T))
    other = RGPCFilter(X, length_scale=0.2, signal_var=0.5, noise_var=0.01)
    other.reset()
    assert other.L is not first.L


# -- log scale and guard (extensions for sharp or unsafe regions) --------------

def test_log_scale_maps_a_geometric_grid_onto_the_unit_interval():
    ad = RGPAdapter(["T", "a"], [3.0, 5.0], [15.0, 25.0], "max", 0.1, points_per_dim=5, log_scale=["T"])
    periods = np.unique(ad.basis[:, 0])
    np.testing.assert_allclose(periods[[0, -1]], [3.0, 15.0])
    np.testing.assert_allclose(periods[1:] / periods[:-1], 5.0 ** 0.25)  # even in log T
    np.testing.assert_allclose(np.unique(ad.basis[:, 1]), [5.0, 10.0, 15.0, 20.0, 25.0])  # a stays linear
    u = np.random.default_rng(0).random((20, 2))
    np.testing.assert_allclose(ad.space.to_unit(ad.space.from_unit(u)), u, atol=1e-14)
    ad.reset([np.sqrt(45.0), 15.0])  # the geometric mean of the bounds sits mid-range
    np.testing.assert_allclose(ad.u_c, [0.5, 0.5])


@pytest.mark.parametrize("kwargs,reason", [
    (dict(log_scale=["b"]), "log_scale: b is not an adapted parameter"),
    (dict(lower=[0.0], log_scale=["a"]), "log_scale: a needs a positive lower bound"),
])
def test_log_scale_refuses_unknown_names_and_non_positive_bounds(kwargs, reason):
    args = dict(names=["a"], lower=[1.0], upper=[10.0])
    args.update(kwargs)
    for cls in (RGPAdapter, EntropyDoE):
        with pytest.raises(ValueError, match=reason):
            cls(**args)


def test_log_scale_finds_a_narrow_peak_a_linear_grid_of_the_same_size_straddles():
    """A peak at p = 1.5 in [1, 100] of width 0.3 in log p: the 21-point
    geometric grid has 1.26 (f = 0.71) and 1.58 (0.97) beside it, the
    linear one only 1 (0.16) and 5.95 (0)."""
    dt = 0.1
    f = lambda p: math.exp(-(math.log(p[0] / 1.5) / 0.3) ** 2)  # noqa: E731
    found = {}
    for scale in ((), ("p",)):
        ad = RGPAdapter(["p"], [1.0], [100.0], "max", dt, points_per_dim=21, length_scale=0.05, signal_var=0.3,
                        noise_var=1e-4, tau=0.2, max_rate=0.05, eps_R=0.05, log_scale=scale)
        run_closed_loop(ad, f, [50.0], 400.0, dt, 1e-4, 0.5, seed=1)
        found[scale] = f(ad.best())
    assert found[("p",)] >= 0.7 > 0.2 > found[()]


def guarded_run(ad, f, p0, limit, duration, dt):
    """run_closed_loop with a guard: a commanded p beyond limit makes the adapter avoid it."""
    ad.reset(p0)
    proposals = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        p = ad.propose(t)
        proposals.append(p[0])
        ad.observe(t + dt, p, f(p))
        if p[0] > limit:
            ad.avoid(t + dt)
        if ad.converged:
            break
    return np.array(proposals)


@pytest.mark.parametrize("cls,settings", [
    (RGPAdapter, dict(length_scale=0.2, signal_var=10.0, noise_var=0.1, tau=0.1, eps_R=0.02, min_time=100.0,
                      guard_hold=5.0)),
    (EntropyDoE, dict(points_per_dim=21, K=2.0, K_sel=20.0, eps_R=0.02, min_time=60.0, guard_hold=5.0)),
], ids=["rgp", "entropy_doe"])
def test_a_guard_keeps_the_adaptation_out_of_the_region_it_would_explore(cls, settings):
    dt, limit = 0.1, 9.5
    f = lambda p: 3.0 - 0.1 * (p[0] - 7.0) ** 2  # noqa: E731  (max 3 at 7, inside the safe side)
    free = cls(["theta"], [-5.0], [15.0], "max", dt, **settings)
    assert guarded_run(free, f, [0.0], math.inf, 300.0, dt).max() > limit + 1.0  # unguarded, it goes there
    ad = cls(["theta"], [-5.0], [15.0], "max", dt, **settings)
    proposals = guarded_run(ad, f, [0.0], limit, 300.0, dt)
    step = ad.max_rate * 20.0 * dt if cls is RGPAdapter else 20.0 * (1.0 - math.exp(-dt / ad.tau_f))
    assert 1 <= ad.guard_events <= 4  # each event also drops the target: no bumping against the limit
    assert ad.converged
    assert proposals.max() <= limit + 2 * step  # a sample past the limit, then back
    grid = ad.basis[:, 0] if cls is RGPAdapter else ad.grid[:, 0]
    assert not ad.reduced_mask[np.argmin(np.abs(grid - proposals.max()))]  # where it hit the limit is left out
    assert ad.best()[0] <= limit and abs(ad.best()[0] - 7.0) <= 2.0


@pytest.mark.parametrize("cone", [45.0, 30.0, 0.0])
def test_a_guard_leaves_out_the_cone_beyond_the_commanded_point_as_seen_from_the_optimum(cone):
    """avoid() against its reference form: the grid points nearest u_c and
    the target, and every grid point x != u_c with angle(x - u_c, u_c - p*)
    <= cone, where p* is the perceived optimum."""
    ad = RGPAdapter(["a", "b"], [0.0, 0.0], [1.0, 1.0], "max", 0.1, points_per_dim=11, length_scale=0.3,
                    signal_var=1.0, noise_var=1e-3, average_window=0.1, guard_cone=cone)
    ad.reset([0.2, 0.3])
    node = lambda p: int(np.argmin(((ad.X - p) ** 2).sum(axis=1)))  # noqa: E731
    at_optimum = node([0.2, 0.3])
    ad._has_estimate, ad._best_index = (lambda: True), (lambda: at_optimum)  # the perceived optimum p*
    optimum = ad.X[at_optimum]
    ad.u_c = [0.53, 0.61]  # on its way to a target, where the guard trips
    ad.target = node([0.9, 0.8])
    before = ad.mask.copy()
    ad.avoid(5.0)
    expected = set()
    for u in ([0.53, 0.61], [0.9, 0.8]):
        expected.add(min(range(len(ad.X)), key=lambda i: math.dist(ad.X[i], u)))
    direction = (0.53 - optimum[0], 0.61 - optimum[1])
    for i, (a, b) in enumerate(ad.X.tolist()):
        rel = (a - 0.53, b - 0.61)
        dist = math.hypot(*rel)
        if cone > 0 and dist > 0 and (rel[0] * direction[0] + rel[1] * direction[1]) >= (
                math.cos(math.radians(cone)) * dist * math.hypot(*direction)):
            expected.add(i)
    assert set(np.flatnonzero(before & ~ad.mask).tolist()) == expected
    assert ad.mask_changes == len(expected) and ad.guard_events == 1
    assert ad.mask[at_optimum]  # the optimum it retreats to stays
    if cone == 45.0:
        assert len(expected) > 20  # a wedge of the square, not two points
        assert not ad.mask[node([1.0, 1.0])] and ad.mask[node([1.0, 0.0])]


def test_the_guard_cone_is_checked():
    for value, word in ((90.0, "below 90"), (-1.0, "guard_cone"), ("wide", "guard_cone")):
        with pytest.raises(ValueError, match=word):
            RGPAdapter(["a"], [0.0], [1.0], guard_cone=value)
        with pytest.raises(ValueError, match=word):
            EntropyDoE(["a"], [0.0], [1.0], guard_cone=value)


def test_a_guard_cone_keeps_a_2d_adaptation_off_a_limit_it_would_otherwise_keep_meeting():
    """A bowl whose maximum (0.55, 0.5) lies just inside a limit a + b <= 1.2 (the guard trips beyond
    it), from the far corner: with the cone, a third of the trips and of the steps beyond the limit."""
    def run(cone, seed):
        ad = RGPAdapter(["a", "b"], [0.0, 0.0], [1.0, 1.0], "max", 0.1, points_per_dim=15, length_scale=0.25,
                        signal_var=0.5, noise_var=1e-3, tau=0.2, max_rate=0.05, eps_R=0.02, min_time=100.0,
                        guard_hold=3.0, guard_cone=cone)
        ad.reset([0.1, 0.1])
        rng = np.random.default_rng(seed)
        beyond = 0
        for k in range(6000):
            t = 0.1 * k
            p = ad.propose(t)
            ad.observe(t + 0.1, p, 1.0 - (p[0] - 0.55) ** 2 - (p[1] - 0.5) ** 2 + 0.01 * rng.standard_normal())
            if p[0] + p[1] > 1.2:
                beyond += 1
                ad.avoid(t + 0.1)
            if ad.converged:
                break
        return ad.guard_events, beyond, ad.best()

    for seed in range(3):
        (events, beyond, best), (events0, beyond0, _) = run(45.0, seed), run(0.0, seed)
        assert 3 * events < events0 and 3 * beyond < beyond0, (seed, events, events0, beyond, beyond0)  # 9 vs 57-59
        assert best.sum() <= 1.2 and math.dist(best, (0.55, 0.5)) < 0.15


def _lagged_plant_optimum(response_lag, seed, T=4.0):
    """Where RGP-C converges on a plant whose index follows f(p) through a
    first-order lag of T seconds (f's minimum at p = 0.6, a grid point)."""
    import math

    from codesign.inner import RGPAdapter

    def f(p):
        return 1.0 + 4.0 * (p - 0.6) ** 2 + (2.0 * (0.3 - p) if p < 0.3 else 0.0)

    ad = RGPAdapter(["p"], [0.0], [1.0], "min", 0.05, points_per_dim=21, length_scale=0.25, signal_var=0.3,
                    noise_var=1e-4, tau=1.0, max_rate=0.05, eps_R=0.02, min_time=60, response_lag=response_lag)
    ad.reset([0.5])
    rng = np.random.default_rng(seed)
    y, t, dt = f(0.5), 0.0, 0.05
    while not ad.converged and t < 600:
        p = float(ad.propose(t)[0])
        t += dt
        y += (1.0 - math.exp(-dt / T)) * (f(p) - y)  # the plant's lag, exact for a held p
        ad.observe(t, [p], y + 0.01 * rng.standard_normal())
    assert ad.converged
    return float(ad.best()[0])


def test_rgpc_with_the_response_lag_modelled_converges_onto_the_optimum_of_a_lagged_plant():
    with_lag = [_lagged_plant_optimum(4.0, seed) for seed in range(5)]
    without = [_lagged_plant_optimum(0.0, seed) for seed in range(5)]
    assert all(abs(p - 0.6) < 0.025 for p in with_lag), with_lag  # the grid point of the optimum, every seed
    assert sum(abs(p - 0.6) > 0.025 for p in without) >= 3, without  # charged to the present point: off by a step


def test_response_lag_low_passes_the_measurement_row_and_returns_to_it_after_a_dwell():
    from codesign.inner.rgpc_filter import RGPCFilter

    X = np.linspace(0, 1, 11)[:, None]
    filt = RGPCFilter(X, 0.2, 1.0, 1e-3, 1.0, 0.1, response_lag=2.0)
    filt.reset()
    filt.update([0.2], 1.0, 0.1)
    J_a, _ = filt.interpolate([0.2])
    J_b, _ = filt.interpolate([0.8])
    _, h, _, _, g, _ = filt.measurement(0.2, [0.8], 1.0)
    a = np.exp(-0.1 / 2.0)
    assert np.allclose(g, a * J_a + (1 - a) * J_b)  # the row of the recent path, not of the present point
    t = 0.1
    for _ in range(400):  # 40 s = 20 lags at 0.8
        t += 0.1
        filt.update([0.8], 1.0, t)
    _, _, _, _, g, _ = filt.measurement(t + 0.1, [0.8], 1.0)
    assert np.allclose(g, J_b, atol=1e-8)
    with pytest.raises(ValueError, match="response_lag"):
        RGPCFilter(X, response_lag=-1.0)


def _transient_plant_optimum(outlier_z, seed):
    """Where RGP-C converges when visiting p < 0.35 sets off a disturbance of
    the plant (+1 decaying over 4 s, oscillating at 1.5 s) that lasts while
    the parameters travel back: f's minimum at p = 0.6, AR(1) noise as the
    filter models it."""
    from codesign.inner import RGPAdapter

    def f(p):
        return 1.0 + 2.0 * (p - 0.6) ** 2

    ad = RGPAdapter(["p"], [0.0], [1.0], "min", 0.05, points_per_dim=21, length_scale=0.25, signal_var=0.3,
                    noise_var=1e-4, tau=1.0, max_rate=0.05, eps_R=0.02, min_time=60, outlier_z=outlier_z)
    ad.reset([0.5])
    rng = np.random.default_rng(seed)
    t, dt, t_kick, noise = 0.0, 0.05, None, 0.0
    psi = math.exp(-dt / 1.0)
    while not ad.converged and t < 600:
        p = float(ad.propose(t)[0])
        t += dt
        if t_kick is None and p < 0.35:
            t_kick = t
        disturbance = (0.0 if t_kick is None else
                       math.exp(-(t - t_kick) / 4.0) * (1.0 + 0.5 * math.sin(2 * math.pi * (t - t_kick) / 1.5)))
        noise = psi * noise + math.sqrt(1e-4 * (1 - psi * psi)) * rng.standard_normal()
        ad.observe(t, [p], f(p) + disturbance + noise)
    assert ad.converged and t_kick is not None
    return float(ad.best()[0])


def test_the_robust_update_keeps_a_transient_set_off_at_the_edge_from_moving_the_optimum():
    robust = [_transient_plant_optimum(4.0, seed) for seed in range(5)]
    plain = [_transient_plant_optimum(None, seed) for seed in range(5)]
    assert all(abs(p - 0.6) < 0.025 for p in robust), robust  # the optimum's grid point, every seed
    assert sum(abs(p - 0.6) > 0.025 for p in plain) >= 4, plain  # the transient charged to the path back


def test_the_robust_update_inflates_R_by_the_squared_excess_z_score_and_leaves_ordinary_samples_alone():
    X = np.linspace(0.0, 1.0, 11)[:, None]
    robust = RGPCFilter(X, 0.2, 1.0, 1e-3, 1.0, 0.1, outlier_z=4.0)
    plain = RGPCFilter(X, 0.2, 1.0, 1e-3, 1.0, 0.1)
    for filt in (robust, plain):
        filt.reset()
    rng = np.random.default_rng(0)
    for t in np.arange(1, 201) * 0.1:  # samples of f as the model describes them: bit for bit the plain filter
        u = [0.5 + 0.3 * math.sin(t)]
        y = 0.2 * math.cos(3 * u[0]) + 0.02 * rng.standard_normal()
        robust.update(u, y, t)
        plain.update(u, y, t)
    assert robust.n_inflated == 0
    assert np.array_equal(robust.kf.x, plain.kf.x) and np.array_equal(robust.kf.P, plain.kf.P)
    t, u = 20.1, [0.5 + 0.3 * math.sin(20.1)]
    mean, var = plain.predict(u)
    y = mean + 30.0 * math.sqrt(var + 1e-3)  # 30 predictive sd off
    z, h, R, _, _, _ = plain.measurement(t, u, y)
    plain.update_scalar(z, h, R * (30.0 / 4.0) ** 2)  # the reference: R' inflated by (z / outlier_z)^2
    robust.update(u, y, t)
    assert robust.n_inflated == 1 and robust.z_score == pytest.approx(30.0, rel=1e-9)
    assert np.allclose(robust.kf.x, plain.kf.x, rtol=0, atol=1e-12)
    assert np.allclose(robust.kf.P, plain.kf.P, rtol=0, atol=1e-12)
    robust.update(u, mean, t + 0.1)  # back to normal: y_(k-1) is in the difference, so it is inflated too
    assert robust.n_inflated == 2 and robust.z_score < 4.0
    with pytest.raises(ValueError, match="outlier_z"):
        RGPCFilter(X, outlier_z=-1.0)
    assert RGPCFilter(X, outlier_z=0).outlier_z is None  # 0: off


@pytest.mark.parametrize("cls", [RGPAdapter, EntropyDoE])
def test_grid_neighbours_are_the_grid_points_one_step_along_each_axis(cls):
    """outer.refine's candidates: a point of the grid (here even in log T) and the grid points one index
    away along each axis, none beyond the bounds; a point off the grid counts from its nearest grid point."""
    ad = cls(["a", "T"], [5.0, 3.0], [25.0, 15.0], "max", 0.1, points_per_dim=[5, 9], log_scale=["T"])
    grid = ad.grid.reshape(5, 9, 2)  # last coordinate fastest
    near = ad.grid_neighbours(grid[2, 4])
    assert np.allclose(near, [grid[2, 4], grid[1, 4], grid[3, 4], grid[2, 3], grid[2, 5]], rtol=1e-12)
    assert near[3][1] / near[0][1] == pytest.approx(near[0][1] / near[4][1])  # even in log T: a ratio
    corner = ad.grid_neighbours(grid[4, 0])  # upper a, lower T: one neighbour each
    assert np.allclose(corner, [grid[4, 0], grid[3, 0], grid[4, 1]], rtol=1e-12)
    off = ad.grid_neighbours([grid[2, 4][0] + 1.0, grid[2, 4][1] * 1.02])  # 1 deg and 2 % off (steps 5, 22 %)
    assert np.allclose(off[0], grid[2, 4], rtol=1e-12) and len(off) == 5
