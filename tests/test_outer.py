"""Outer-loop numerics (codesign.outer): reference forms of the dissertation's
equations, known optima, and the strategies' contract (purity, exclusion,
determinism, validation)."""
import math

import numpy as np
import pytest
from scipy.special import erfc

from codesign.outer import (
    CandidateSet, DistanceWeightedRegression, FeasibilityClassifier, GaussianProcess, GOptimalDoE, GPBatchBO,
    IterationSummary, LatinHypercubeSearch, STRATEGIES, acquisition_log_values, confidence_mask, flatness_percent,
    g_efficiency, g_optimal_batch,
    lipschitz_constant, local_penalisation_batch, make_strategy, maximin_batch, negative_log_marginal_likelihood,
    penaliser, perceived_optimum,
    quadratic_regressors, z_test_mask,
)
from codesign.kernels import se_kernel


# ---------------------------------------------------------------------- helpers
def bowl(X):
    """Quadratic test function on [-2, 2] x [0, 4], minimum 1.0 at (0.4, 2.6) (a node of a 21-point grid)."""
    a, b = X[:, 0] - 0.4, X[:, 1] - 2.6
    return 1.0 + a ** 2 + 0.5 * b ** 2 + 0.3 * a * b


BOWL_OPTIMUM = np.array([[0.4, 2.6]])


def bowl_space():
    return CandidateSet(("span", "mass"), [-2.0, 0.0], [2.0, 4.0], points_per_axis=21)


def run_study(kind, seed, sense="min", iterations=4, batch=8, noise_sd=0.05, shuffle_tells=False, **settings):
    """A full seeded study on the bowl with noisy observations; returns (strategy, proposals, summaries)."""
    cs = bowl_space()
    strategy = make_strategy(kind, cs, sense, **settings)
    sign = 1.0 if sense == "min" else -1.0
    proposals, summaries = [], []
    noise_rng = np.random.default_rng([seed, 999])
    for it in range(iterations):
        X = strategy.propose(batch, propose_rng(seed, it))
        proposals.append(X)
        y = sign * bowl(X) + noise_sd * noise_rng.standard_normal(len(X))
        order = np.arange(len(X))
        if shuffle_tells:
            order = np.random.default_rng([seed, it, 7]).permutation(len(X))
        for i in order:  # one episode at a time, as results arrive
            strategy.tell(X[i:i + 1], y[i:i + 1], np.array([noise_sd ** 2]))
        summaries.append(strategy.update(update_rng(seed, it)))
    return strategy, proposals, summaries


def propose_rng(seed, iteration):
    """The study's generator for propose(); update() gets its own stream, so a resumed study can
    replay tell/update without calling propose()."""
    return np.random.default_rng([seed, iteration, 0])


def update_rng(seed, iteration):
    return np.random.default_rng([seed, iteration, 1])


def fitted_gp(seed=0, n=25, noise="given+fitted", f=None, d=2, restarts=2):
    rng = np.random.default_rng(seed)
    X = rng.uniform(size=(n, d))
    f = f or (lambda U: np.sin(5.0 * U[:, 0]) + 0.5 * np.cos(3.0 * U[:, 1]))
    y = f(X) + 0.01 * rng.standard_normal(n)
    return GaussianProcess(noise=noise, restarts=restarts).fit(X, y, np.full(n, 1e-4), rng=rng), X, y


# ---------------------------------------------------------------------- candidate set
def test_candidate_set_default_grid_sizes():
    assert CandidateSet(("a", "b"), [0, 0], [1, 1]).points_per_axis.tolist() == [41, 41]
    assert CandidateSet(tuple("abc"), [0] * 3, [1] * 3).points_per_axis.tolist() == [27] * 3
    cs4 = CandidateSet(tuple("abcd"), [0] * 4, [1] * 4)
    assert cs4.points_per_axis.tolist() == [11] * 4 and cs4.size == 11 ** 4 <= 20000 < 12 ** 4
    assert CandidateSet(("a",), [0], [1]).size == 41


def test_candidate_set_maps_and_nearest():
    cs = CandidateSet(("x", "y"), [-1.0, 10.0], [1.0, 20.0], points_per_axis=(5, 3))
    assert cs.points.shape == (15, 2) and cs.unit.min() == 0.0 and cs.unit.max() == 1.0
    np.testing.assert_allclose(cs.from_unit(cs.to_unit(cs.points)), cs.points)
    np.testing.assert_array_equal(cs.nearest(cs.points), np.arange(cs.size))
    assert cs.points[cs.nearest([[0.49, 14.0]])[0]].tolist() == [0.5, 15.0]
    assert cs.nearest([[5.0, 0.0]])[0] == cs.nearest([[1.0, 10.0]])[0]  # outside -> boundary node


@pytest.mark.parametrize("lower, upper, word", [([0, 2], [1, 2], "empty"), ([0, 3], [1, 2], "inverted")])
def test_candidate_set_bad_bounds_name_the_parameter(lower, upper, word):
    with pytest.raises(ValueError, match=rf"{word} bounds for 'mass'"):
        CandidateSet(("span", "mass"), lower, upper)


def test_candidate_set_mask_only_shrinks():
    cs = bowl_space()
    assert cs.mask.all() and cs.reduced_percent() == 0.0
    with pytest.raises(ValueError):
        cs.mask[0] = False  # read-only view
    keep = np.ones(cs.size, dtype=bool)
    keep[:100] = False
    cs.shrink(keep)
    assert cs.reduced_percent() == pytest.approx(100.0 * 100 / cs.size)
    with pytest.raises(ValueError, match="mask: the reduced space only shrinks"):
        cs.mask = np.ones(cs.size, dtype=bool)
    with pytest.raises(ValueError, match="points_per_axis"):
        CandidateSet(("a",), [0], [1], points_per_axis=1)


# ---------------------------------------------------------------------- Gaussian process
@pytest.mark.parametrize("standardise", [False, True])
def test_gp_predict_equals_eqs_42_43_with_per_point_noise(standardise):
    rng = np.random.default_rng(3)
    X = rng.uniform(size=(12, 2))
    y = 3.0 + np.sin(4 * X[:, 0]) * X[:, 1]
    noise = rng.uniform(0.001, 0.05, size=12)
    sf2, ell, floor = 1.7, np.array([0.3, 0.6]), 0.002
    gp = GaussianProcess(noise="given+fitted", standardise=standardise,
                         fixed_hyperparameters={"signal_var": sf2, "lengthscales": ell, "noise_floor": floor})
    gp.fit(X, y, noise)
    Xs = rng.uniform(size=(30, 2))

    def k(A, B):  # eq 40 written out
        diff = A[:, None, :] - B[None, :, :]
        return sf2 * np.exp(-0.5 * np.einsum("ijk,k,ijk->ij", diff, 1.0 / ell ** 2, diff))

    Kx = k(X, X) + np.diag(noise + floor)  # K_x with eq 90's per-point variance
    prior = y.mean() if standardise else 0.0
    mean_ref = prior + k(Xs, X) @ np.linalg.solve(Kx, y - prior)  # eq 42
    var_ref = sf2 - np.einsum("ij,ji->i", k(Xs, X), np.linalg.solve(Kx, k(X, Xs)))  # eq 43
    mean, var = gp.predict(Xs)
    np.testing.assert_allclose(mean, mean_ref, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(var, var_ref, rtol=1e-7, atol=1e-10)
    np.testing.assert_allclose(se_kernel(Xs, X, length_scale=ell, signal_var=sf2), k(Xs, X), rtol=1e-12)


def test_gp_mean_gradient_matches_finite_differences():
    gp, _, _ = fitted_gp(seed=1)
    Xs = np.random.default_rng(2).uniform(0.05, 0.95, size=(20, 2))
    h = 1e-6
    fd = np.stack([(gp.predict(Xs + h * e)[0] - gp.predict(Xs - h * e)[0]) / (2 * h) for e in np.eye(2)], axis=1)
    np.testing.assert_allclose(gp.mean_gradient(Xs), fd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("fit_floor", [True, False])
def test_marginal_likelihood_gradient_matches_finite_differences(fit_floor):
    rng = np.random.default_rng(6)
    X = rng.uniform(size=(15, 3))
    y = np.sin(3 * X[:, 0]) - X[:, 1] + 0.1 * rng.standard_normal(15)
    diff2 = (X[:, None, :] - X[None, :, :]) ** 2
    noise = rng.uniform(0.001, 0.01, size=15)
    theta = np.array([0.3, -1.0, -0.5, 0.2] + ([-4.0] if fit_floor else []))
    nll, grad = negative_log_marginal_likelihood(theta, diff2, y, noise, fit_floor)
    # direct form: 1/2 y^T K^-1 y + 1/2 log det K + n/2 log 2 pi
    K = np.exp(theta[0]) * np.exp(-0.5 * (diff2 / np.exp(2 * theta[1:4])).sum(-1)) + np.diag(
        noise + (np.exp(theta[-1]) if fit_floor else 0.0))
    direct = 0.5 * y @ np.linalg.solve(K, y) + 0.5 * np.linalg.slogdet(K)[1] + 7.5 * math.log(2 * math.pi)
    assert nll == pytest.approx(direct, rel=1e-10)
    h = 1e-6
    fd = [(negative_log_marginal_likelihood(theta + h * e, diff2, y, noise, fit_floor)[0]
           - negative_log_marginal_likelihood(theta - h * e, diff2, y, noise, fit_floor)[0]) / (2 * h)
          for e in np.eye(theta.size)]
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-7)


def test_gp_marginal_likelihood_fit_recovers_lengthscales_and_predicts():
    # f varies along x0 only: x0 needs a short length scale, x1 a long one
    f = lambda U: np.sin(2 * np.pi * U[:, 0])
    gp, X, y = fitted_gp(seed=4, n=40, f=f, restarts=3)
    l0, l1 = gp.hyperparameters["lengthscales"]
    assert 0.08 < l0 < 0.5 and l1 > 1.0
    Xt = np.random.default_rng(5).uniform(size=(200, 2))
    mean, var = gp.predict(Xt)
    assert np.sqrt(np.mean((mean - f(Xt)) ** 2)) < 0.03
    # the fit is a local maximum of the marginal likelihood: perturbing any hyperparameter lowers it
    hp = gp.hyperparameters
    base = gp.log_marginal_likelihood_
    noise = np.full(len(y), 1e-4)
    for key, idx in [("signal_var", None), ("lengthscales", 0), ("lengthscales", 1), ("noise_floor", None)]:
        for factor in (0.7, 1.4):
            fixed = {"signal_var": hp["signal_var"], "lengthscales": list(hp["lengthscales"]),
                     "noise_floor": hp["noise_floor"]}
            if idx is None:
                fixed[key] *= factor
            else:
                fixed[key][idx] *= factor
            # only moves that stay inside the fit's bounds (the floor often sits on its lower bound)
            if key == "lengthscales" and not 0.02 <= fixed[key][idx] <= 10.0:
                continue
            if key == "noise_floor" and fixed[key] < gp.noise_floor_bounds[0] * hp["y_scale"] ** 2:
                continue
            other = GaussianProcess(fixed_hyperparameters=fixed).fit(X, y, noise)
            assert other.log_marginal_likelihood_ <= base + 1e-6, (key, idx, factor)


def test_gp_constant_data_and_error_paths():
    X = np.random.default_rng(0).uniform(size=(6, 2))
    gp = GaussianProcess(restarts=1).fit(X, np.full(6, 2.5))
    mean, var = gp.predict(np.random.default_rng(1).uniform(size=(10, 2)))
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(var))
    np.testing.assert_allclose(mean, 2.5, atol=1e-9)
    with pytest.raises(ValueError, match="noise_var"):
        GaussianProcess(noise="given").fit(X, np.arange(6.0))
    with pytest.raises(ValueError, match="noise_var"):
        GaussianProcess(noise="fitted").fit(X, np.arange(6.0), np.ones(6))
    with pytest.raises(ValueError, match="finite"):
        GaussianProcess().fit(X, np.r_[np.arange(5.0), np.nan])
    with pytest.raises(ValueError, match="^noise:"):
        GaussianProcess(noise="white")
    with pytest.raises(RuntimeError, match="fit"):
        GaussianProcess().predict(X)


def test_gp_duplicated_noise_free_inputs_survive_through_jitter():
    X = np.repeat(np.random.default_rng(0).uniform(size=(4, 2)), 3, axis=0)
    y = np.repeat([1.0, 2.0, 0.5, 1.5], 3)
    gp = GaussianProcess(noise="given", restarts=1).fit(X, y, np.zeros(12))
    mean, var = gp.predict(X)
    assert np.all(np.isfinite(mean)) and np.all(var >= 0)
    np.testing.assert_allclose(mean, y, atol=1e-3)


# ---------------------------------------------------------------------- local penalisation
@pytest.mark.parametrize("sense", ["min", "max"])
def test_penaliser_matches_eqs_45_46(sense):
    rng = np.random.default_rng(0)
    x = rng.uniform(size=(50, 3))
    c = rng.uniform(size=3)
    L, M, var = 2.5, 1.2, 0.04
    mu = M + 0.4 if sense == "min" else M - 0.4  # the centre is worse than the best observed
    r = np.linalg.norm(x - c, axis=1)
    if sense == "max":
        z = (L * r - M + mu) / np.sqrt(2 * var)  # eq 46
    else:  # f -> -f: M -> -M, mu -> -mu
        z = (L * r + M - mu) / np.sqrt(2 * var)
    np.testing.assert_allclose(penaliser(x, c, L, M, mu, var, sense), 0.5 * erfc(-z), rtol=1e-12)  # eq 45
    # mirrored data give the same penaliser
    np.testing.assert_allclose(penaliser(x, c, L, -M, -mu, var, "max" if sense == "min" else "min"),
                               penaliser(x, c, L, M, mu, var, sense), rtol=1e-12)
    # it penalises the centre (phi < 1/2) and grows monotonically to 1 away from it
    phi = penaliser(c + np.outer(np.linspace(0, 1, 40), np.ones(3)), c, L, M, mu, var, sense)
    assert phi[0] < 0.5 and np.all(np.diff(phi) >= 0) and phi[-1] > 0.999


def test_local_penalisation_never_returns_close_points():
    min_distance = 0.05
    for seed in range(12):
        rng = np.random.default_rng(seed)
        # data piled against the boundaries and corners, where peers propose duplicates
        X = np.clip(rng.normal(loc=rng.integers(0, 2, size=(15, 2)), scale=0.05), 0, 1)
        y = np.sin(3 * X[:, 0]) + X[:, 1] ** 2 + 0.01 * rng.standard_normal(15)
        gp = GaussianProcess(restarts=0).fit(X, y, np.full(15, 1e-4), rng=rng)
        # continuous candidates, including many within min_distance of each other and of the corners
        C = np.vstack([rng.uniform(size=(300, 2)), np.clip(rng.normal(0.0, 0.02, size=(40, 2)), 0, 1),
                       np.clip(rng.normal(1.0, 0.02, size=(40, 2)), 0, 1)])
        for acquisition in ("variance", "ei", "ucb"):
            for sense in ("min", "max"):
                best = y.min() if sense == "min" else y.max()
                idx = local_penalisation_batch(gp, C, 10, sense, best, acquisition=acquisition, rng=rng,
                                               min_distance=min_distance)
                assert len(idx) == 10 and len(set(idx.tolist())) == 10
                P = C[idx]
                dist = np.linalg.norm(P[:, None] - P[None, :], axis=-1)[np.triu_indices(10, 1)]
                assert dist.min() >= min_distance, (seed, acquisition, sense)


def test_local_penalisation_first_point_is_acquisition_maximiser_and_batch_is_spread():
    gp, X, y = fitted_gp(seed=7)
    C = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=31).unit
    mean, var = gp.predict(C)
    for acquisition in ("variance", "ei", "ucb"):
        idx = local_penalisation_batch(gp, C, 6, "min", y.min(), acquisition=acquisition,
                                       rng=np.random.default_rng(0))
        acq = acquisition_log_values(mean, var, "min", y.min(), acquisition, 2.0, gp.output_scale)
        assert idx[0] == int(np.argmax(acq))
    assert idx.size == 6
    idx = local_penalisation_batch(gp, C, 6, "min", y.min(), rng=np.random.default_rng(0))
    assert idx[0] == int(np.argmax(var))
    # the penalisers push the batch apart: it is not the 6 largest-variance candidates, which cluster
    P = C[idx]
    top = C[np.argsort(-var, kind="stable")[:6]]
    spread = lambda Q: np.linalg.norm(Q[:, None] - Q[None, :], axis=-1)[np.triu_indices(6, 1)].mean()
    assert spread(P) > 2 * spread(top)


def test_local_penalisation_min_and_max_with_mirrored_data_coincide():
    rng = np.random.default_rng(11)
    X = rng.uniform(size=(20, 2))
    y = np.cos(4 * X[:, 0]) + X[:, 0] * X[:, 1]
    C = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=25).unit
    gp_min = GaussianProcess(restarts=2).fit(X, y, np.full(20, 1e-3), rng=np.random.default_rng(1))
    gp_max = GaussianProcess(restarts=2).fit(X, -y, np.full(20, 1e-3), rng=np.random.default_rng(1))
    for acquisition in ("variance", "ei", "ucb"):
        b_min = local_penalisation_batch(gp_min, C, 8, "min", y.min(), acquisition, rng=np.random.default_rng(2))
        b_max = local_penalisation_batch(gp_max, C, 8, "max", (-y).max(), acquisition, rng=np.random.default_rng(2))
        np.testing.assert_array_equal(b_min, b_max)


def test_lipschitz_constant_bounds_the_mean_gradient_and_falls_back_when_flat():
    gp, _, _ = fitted_gp(seed=2)
    C = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=21).unit
    L = lipschitz_constant(gp, C, np.random.default_rng(0))
    fine = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=201).unit
    true_max = np.linalg.norm(gp.mean_gradient(fine), axis=1).max()
    assert true_max * 0.999 <= L <= true_max * 1.01
    flat = GaussianProcess(restarts=0).fit(C[:5], np.full(5, 3.0))
    assert lipschitz_constant(flat, C, np.random.default_rng(0)) == pytest.approx(10.0 * flat.output_scale)


def test_maximin_batch_is_space_filling_and_deterministic():
    C = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=11).unit
    idx = maximin_batch(C, 5)
    assert C[idx[0]].tolist() == [0.5, 0.5]
    assert sorted(map(tuple, C[idx[1:]].tolist())) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    np.testing.assert_array_equal(idx, maximin_batch(C, 5))
    # existing points are kept away from
    assert C[maximin_batch(C, 1, existing_unit=[[0.0, 0.0]])[0]].tolist() == [1.0, 1.0]


# ---------------------------------------------------------------------- G-optimal DoE
def test_quadratic_regressors_columns():
    Z = quadratic_regressors(np.array([[0.0, 1.0], [0.5, 0.75]]))
    # v = 2u - 1: [1, v0, v1, v0^2, v0 v1, v1^2]
    np.testing.assert_allclose(Z, [[1, -1, 1, 1, -1, 1], [1, 0, 0.5, 0, 0, 0.25]])
    assert quadratic_regressors(np.zeros((3, 4))).shape == (3, 15)


def test_g_optimal_recovers_the_known_1d_quadratic_design():
    # for a quadratic on an interval the G-optimal 3-point design is {ends, centre}, with G-efficiency 1
    C = np.linspace(0, 1, 21)[:, None]
    idx = g_optimal_batch(C, 3, np.random.default_rng(0))
    assert C[idx, 0].tolist() == [0.0, 0.5, 1.0]
    assert g_efficiency(quadratic_regressors(C[idx]), quadratic_regressors(C)) == pytest.approx(1.0)
    # the 3^2 factorial of a 2D quadratic: p / (n max d) = 6 / (9 * 0.8055...) (textbook value 0.828)
    g = np.array([[a, b] for a in (0, 0.5, 1) for b in (0, 0.5, 1)])
    grid = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=41).unit
    assert g_efficiency(quadratic_regressors(g), quadratic_regressors(grid)) == pytest.approx(0.8276, abs=1e-3)
    assert g_efficiency(quadratic_regressors(g[:4]), quadratic_regressors(grid)) == 0.0  # singular


@pytest.mark.parametrize("d, n", [(2, 8), (2, 12), (3, 14)])
def test_g_optimal_batch_beats_random_batches(d, n):
    C = CandidateSet(tuple("abc"[:d]), [0] * d, [1] * d, points_per_axis=15 if d == 2 else 9).unit
    Zc = quadratic_regressors(C)
    idx = g_optimal_batch(C, n, np.random.default_rng(0))
    assert len(set(idx.tolist())) == n
    eff = g_efficiency(Zc[idx], Zc)
    rng = np.random.default_rng(1)
    random_effs = [g_efficiency(Zc[rng.choice(len(C), n, replace=False)], Zc) for _ in range(50)]
    assert eff > max(random_effs)
    assert 0.0 < eff <= 1.0 + 1e-12


def test_g_optimal_batch_augments_existing_points():
    C = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=15).unit
    Zc = quadratic_regressors(C)
    existing = C[g_optimal_batch(C, 8, np.random.default_rng(0))]
    new = g_optimal_batch(C, 4, np.random.default_rng(0), existing_unit=existing)
    alone = g_optimal_batch(C, 4, np.random.default_rng(0))
    both = lambda idx: g_efficiency(np.vstack([quadratic_regressors(existing), Zc[idx]]), Zc)
    assert both(new) >= both(alone)


def test_distance_weighted_regression_matches_eqs_32_33_and_brute_force_K_r():
    rng = np.random.default_rng(0)
    f = lambda U: np.sin(4 * U[:, 0]) + (U[:, 1] - 0.3) ** 2
    Xt, Xv = rng.uniform(size=(30, 2)), rng.uniform(size=(10, 2))
    yt, yv = f(Xt) + 0.02 * rng.standard_normal(30), f(Xv) + 0.02 * rng.standard_normal(10)
    dwr = DistanceWeightedRegression(K_r_bounds=(1e-2, 1e4)).fit(Xt, yt, Xv, yv)
    # eqs 32-33 written out at the chosen K_r
    Xq = rng.uniform(size=(7, 2))
    w = np.exp(-dwr.K_r * ((Xq[:, None] - Xt[None]) ** 2).sum(-1))
    np.testing.assert_allclose(dwr.predict(Xq), (w @ yt) / w.sum(1), rtol=1e-10)
    # eq 34 written out, and a brute-force scan of S(K_r)
    S_of = lambda K: np.sqrt(np.mean((yv - DistanceWeightedRegression._average(
        ((Xv[:, None] - Xt[None]) ** 2).sum(-1), yt, K)) ** 2))
    assert dwr.S == pytest.approx(S_of(dwr.K_r), rel=1e-12)
    scan = np.exp(np.linspace(np.log(1e-2), np.log(1e4), 4001))
    S_scan = np.array([S_of(K) for K in scan])
    assert dwr.S <= S_scan.min() * (1 + 1e-6)
    assert abs(np.log(dwr.K_r) - np.log(scan[np.argmin(S_scan)])) < 0.01
    # leave-one-out S without validation points; a single point gives S = inf
    loo = DistanceWeightedRegression().fit(Xt, yt)
    assert math.isfinite(loo.S) and loo.S > 0
    assert DistanceWeightedRegression().fit(Xt[:1], yt[:1]).S == math.inf
    with pytest.raises(ValueError, match="^K_r_bounds"):
        DistanceWeightedRegression(K_r_bounds=(10, 1))


def test_z_test_mask_is_eq_35():
    mean = np.array([3.0, 1.0, 1.2, 2.0, 5.0])
    S = 0.3
    z = (mean - 1.0) / (S * np.sqrt(2))
    np.testing.assert_array_equal(z_test_mask(mean, S, "min"), z <= 1.96)
    np.testing.assert_array_equal(z_test_mask(-mean, S, "max"), z <= 1.96)
    assert z_test_mask(mean, math.inf, "min").all()
    mask = np.array([True, True, True, False, True])
    assert not z_test_mask(mean, 10.0, "min", mask=mask)[3]  # never re-admits
    assert z_test_mask(np.full(4, 2.0), 0.0, "min").all()  # exact ties are kept with S = 0


# ---------------------------------------------------------------------- reduction
def test_confidence_mask_is_eqs_47_49():
    mean = np.array([2.0, 1.0, 1.5, 3.0, 1.1])
    var = np.array([0.04, 0.01, 0.09, 0.01, 0.0])
    mask = np.ones(5, dtype=bool)
    upper_star = 1.0 + 1.96 * 0.1
    expected = ~(mean - 1.96 * np.sqrt(var) >= upper_star)
    np.testing.assert_array_equal(confidence_mask(mean, var, mask, "min"), expected)
    np.testing.assert_array_equal(confidence_mask(-mean, var, mask, "max"), expected)
    assert perceived_optimum(mean, mask, "min") == 1 and perceived_optimum(-mean, mask, "max") == 1
    # the perceived optimum is the best over the current mask, and is always kept
    mask2 = np.array([True, False, True, True, True])
    kept = confidence_mask(mean, var, mask2, "min")
    assert kept[4] and not kept[1] and not kept[3]
    # zero variance everywhere: ties with the optimum are kept, worse points go
    np.testing.assert_array_equal(confidence_mask(np.array([1.0, 1.0, 2.0]), np.zeros(3), np.ones(3, bool), "min"),
                                  [True, True, False])
    with pytest.raises(ValueError, match="empty"):
        perceived_optimum(mean, np.zeros(5, dtype=bool), "min")


def test_flatness_percent():
    mean = np.array([2.0, 2.5, 4.0])
    assert flatness_percent(mean, np.ones(3, bool)) == pytest.approx(100.0)
    assert flatness_percent(mean, np.ones(3, bool), "max") == pytest.approx(50.0)
    assert flatness_percent(mean, np.array([True, True, False])) == pytest.approx(25.0)
    assert flatness_percent(np.full(3, 0.0), np.ones(3, bool)) == 0.0


# ---------------------------------------------------------------------- strategies
FAST = {"gp_bo": {"restarts": 0}, "g_optimal": {"exchange_starts": 1}}


# reduced percent expected on average after 4 batches of 8, and how far (unit-cube distance) the
# perceived optimum may sit from the true one: the GP finds the optimum node; the distance-weighted
# average of eq 32 is a smoother, biased towards the data, and the G-optimal batches sit on the
# boundary of the reduced space (the dissertation's reason to prefer the GP)
@pytest.mark.slow
@pytest.mark.parametrize("kind, min_reduced, max_miss, mean_miss", [("gp_bo", 90.0, 0.051, 0.01),
                                                                    ("g_optimal", 50.0, 0.4, 0.15)])
def test_reduction_never_removes_the_optimum_and_reduces_the_space(kind, min_reduced, max_miss, mean_miss):
    optimum = bowl_space().nearest(BOWL_OPTIMUM)[0]
    reduced, misses = [], []
    for seed in range(20):
        strategy, _, summaries = run_study(kind, seed, **FAST[kind])
        assert strategy.candidates.mask[optimum], (kind, seed)
        assert all(np.diff([s.reduced_percent for s in summaries]) >= 0)
        reduced.append(summaries[-1].reduced_percent)
        best = np.array(list(summaries[-1].best_point.values()))
        misses.append(np.linalg.norm((best - BOWL_OPTIMUM[0]) / 4.0))
    assert np.mean(reduced) > min_reduced
    assert max(misses) < max_miss and np.mean(misses) < mean_miss


@pytest.mark.parametrize("kind", ["gp_bo", "g_optimal"])
def test_maximisation_keeps_the_optimum(kind):
    optimum = bowl_space().nearest(BOWL_OPTIMUM)[0]
    reduced = []
    for seed in range(4):
        strategy, _, summaries = run_study(kind, seed, sense="max", **FAST[kind])
        assert strategy.candidates.mask[optimum]
        assert summaries[-1].predicted_J < -0.5  # values told in the natural sense: -J
        reduced.append(summaries[-1].reduced_percent)
    assert np.mean(reduced) > 30.0


@pytest.mark.parametrize("kind", ["gp_bo", "g_optimal"])
def test_replay_is_bit_identical_whatever_the_order_of_results(kind):
    a, props_a, sums_a = run_study(kind, 5, iterations=3, **FAST[kind])
    b, props_b, sums_b = run_study(kind, 5, iterations=3, shuffle_tells=True, **FAST[kind])
    for Xa, Xb in zip(props_a, props_b):
        np.testing.assert_array_equal(Xa, Xb)
    np.testing.assert_array_equal(a.candidates.mask, b.candidates.mask)
    assert [s.to_dict() for s in sums_a] == [s.to_dict() for s in sums_b]


@pytest.mark.parametrize("kind", ["gp_bo", "g_optimal"])
def test_resume_by_replaying_tell_exclude_update_reaches_the_same_decisions(kind):
    seed = 3
    original = make_strategy(kind, bowl_space(), "min", **FAST[kind])
    record = []  # what the store keeps: per iteration the successful and the failed designs
    for it in range(3):
        X = original.propose(8, propose_rng(seed, it))
        ok, failed = X[1:], X[:1]
        y = bowl(ok) + 0.05 * np.random.default_rng([seed, it, 5]).standard_normal(len(ok))
        original.exclude(failed)
        original.tell(ok, y, np.full(len(ok), 0.05 ** 2))
        record.append((ok, y, failed, original.update(update_rng(seed, it))))
    resumed = make_strategy(kind, bowl_space(), "min", **FAST[kind])
    for it, (ok, y, failed, summary) in enumerate(record):
        resumed.exclude(failed)
        for i in reversed(range(len(ok))):  # results stored in another order
            resumed.tell(ok[i:i + 1], y[i:i + 1], [0.05 ** 2])
        assert resumed.update(update_rng(seed, it)).to_dict() == summary.to_dict()
    np.testing.assert_array_equal(resumed.candidates.mask, original.candidates.mask)
    np.testing.assert_array_equal(resumed.propose(8, propose_rng(seed, 3)), original.propose(8, propose_rng(seed, 3)))


@pytest.mark.parametrize("cls", [GPBatchBO, GOptimalDoE])
def test_propose_is_pure_and_never_proposes_excluded_points(cls):
    cs = bowl_space()
    strategy = cls(cs, "min", **({"restarts": 0} if cls is GPBatchBO else {"exchange_starts": 1}))
    failed = []
    for it in range(3):
        X1 = strategy.propose(8, np.random.default_rng([1, it]))
        X2 = strategy.propose(8, np.random.default_rng([1, it]))
        np.testing.assert_array_equal(X1, X2)
        assert len({tuple(x) for x in X1}) == len(X1) == 8
        assert cs.mask[cs.nearest(X1)].all()
        # the first two of each batch fail, the rest succeed
        failed.extend(X1[:2])
        strategy.exclude(X1[:2])
        strategy.tell(X1[2:], bowl(X1[2:]), np.full(6, 1e-3))
        before = (cs.mask.copy(), strategy.n_successful)
        strategy.propose(8, np.random.default_rng(9))
        assert np.array_equal(cs.mask, before[0]) and strategy.n_successful == before[1]
        strategy.update(np.random.default_rng([1, it]))
        for k in range(3):
            X = strategy.propose(8, np.random.default_rng([2, it, k]))
            assert not strategy.excluded[cs.nearest(X)].any()
            assert not {tuple(x) for x in X} & {tuple(f) for f in failed}


def test_propose_returns_fewer_points_only_when_few_remain():
    cs = CandidateSet(("a", "b"), [0, 0], [1, 1], points_per_axis=3)
    for cls in (GPBatchBO, GOptimalDoE):
        s = cls(cs, "min")
        s.exclude(cs.points[:4])
        assert len(s.propose(8, np.random.default_rng(0))) == 5


@pytest.mark.parametrize("cls", [GPBatchBO, GOptimalDoE])
def test_update_without_successful_episodes_raises(cls):
    cs = bowl_space()
    s = cls(cs, "min")
    with pytest.raises(ValueError, match="no successful episodes"):
        s.update(np.random.default_rng(0))
    s.exclude(s.propose(4, np.random.default_rng(0)))
    with pytest.raises(ValueError, match="no successful episodes"):
        s.update(np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="update"):
        s.predict(cs.points[:2])
    with pytest.raises(ValueError, match="^y: .*exclude"):
        s.tell(cs.points[:1], [np.nan])
    with pytest.raises(ValueError, match="^X: .*outside the bounds"):
        s.tell([[5.0, 1.0]], [1.0])


@pytest.mark.parametrize("cls", [GPBatchBO, GOptimalDoE])
def test_constant_objective_gives_finite_model_and_rejects_nothing(cls):
    cs = bowl_space()
    s = cls(cs, "min")
    X = s.propose(8, np.random.default_rng(0))
    s.tell(X, np.full(8, 4.2))
    summary = s.update(np.random.default_rng(0))
    mean, var = s.predict(cs.points)
    assert np.all(np.isfinite(mean)) and np.all(np.isfinite(var))
    assert summary.predicted_J == pytest.approx(4.2) and summary.reduced_percent == 0.0
    assert summary.flatness_percent == pytest.approx(0.0, abs=1e-6)
    assert len(s.propose(8, np.random.default_rng(1))) == 8


def test_iteration_summary_and_single_point_updates():
    cs = bowl_space()
    s = GOptimalDoE(cs, "min")
    X = s.propose(1, np.random.default_rng(0))
    s.tell(X, bowl(X))
    summary = s.update(np.random.default_rng(0))
    assert isinstance(summary, IterationSummary)
    assert summary.model["S"] == math.inf and summary.reduced_percent == 0.0
    assert set(summary.best_point) == {"span", "mass"}
    g = GPBatchBO(bowl_space(), "min")
    g.tell(X, bowl(X), [1e-3])
    summary = g.update(np.random.default_rng(0))
    assert summary.predicted_J == pytest.approx(bowl(X)[0], abs=0.05) and summary.n_successful == 1
    assert {"signal_var", "lengthscales", "noise_floor"} <= set(summary.model)


def test_g_optimal_validation_split():
    for batch, n_val in [(8, 2), (4, 1), (3, 1), (2, 0)]:
        s = GOptimalDoE(bowl_space(), "min", exchange_starts=1)
        X = s.propose(batch, np.random.default_rng(0))
        s.tell(X, bowl(X))
        summary = s.update(np.random.default_rng(0))
        assert summary.model["n_validation"] == n_val and summary.model["n_train"] == batch - n_val
        assert summary.model["S_kind"] == ("validation" if n_val else "leave-one-out")


def test_noise_mode_given_needs_every_variance():
    s = GPBatchBO(bowl_space(), "min", noise="given")
    X = s.propose(4, np.random.default_rng(0))
    s.tell(X[:2], bowl(X[:2]), [1e-3, 1e-3])
    s.tell(X[2:], bowl(X[2:]))
    with pytest.raises(ValueError, match="^noise: 'given' needs noise_var"):
        s.update(np.random.default_rng(0))


@pytest.mark.parametrize("kind, name, value", [
    ("gp_bo", "acquisition", "pi"), ("gp_bo", "beta", -1.0), ("gp_bo", "k_conf", float("nan")),
    ("gp_bo", "noise", "white"), ("gp_bo", "restarts", 1.5), ("gp_bo", "lengthscale_bounds", (1.0, 0.1)),
    ("gp_bo", "min_distance", -0.1),
    ("g_optimal", "validation_fraction", 1.0), ("g_optimal", "validation_fraction", 0.0),
    ("g_optimal", "z_threshold", -2.0), ("g_optimal", "K_r_bounds", (0, 10)), ("g_optimal", "augment", "yes"),
    ("g_optimal", "exchange_starts", 0),
])
def test_setting_errors_name_the_setting(kind, name, value):
    with pytest.raises(ValueError, match=rf"^{name}: "):
        make_strategy(kind, bowl_space(), "min", **{name: value})


def test_unknown_kind_setting_and_sense():
    with pytest.raises(ValueError, match="^kind: 'bayes'"):
        make_strategy("bayes", bowl_space(), "min")
    with pytest.raises(ValueError, match="^z_threshold: not a setting of GPBatchBO"):
        make_strategy("gp_bo", bowl_space(), "min", z_threshold=2.0)
    with pytest.raises(ValueError, match="^sense"):
        make_strategy("g_optimal", bowl_space(), "minimise")
    assert set(STRATEGIES) == {"gp_bo", "g_optimal", "lhs_search"}
    for cls in STRATEGIES.values():
        defaults = {k: v for k, (v, _) in cls.SETTINGS.items()}
        assert cls(bowl_space(), "min", **defaults).settings == {
            k: (tuple(v) if isinstance(v, tuple) else v) for k, v in defaults.items()}
        assert all(isinstance(desc, str) and desc for _, desc in cls.SETTINGS.values())


@pytest.mark.parametrize("repeat", [False, True])
def test_gp_batches_leave_out_designs_already_run_unless_repeats_are_asked_for(repeat):
    cs = CandidateSet(("a", "b"), (0.0, 0.0), (1.0, 1.0), 9)
    strategy = make_strategy("gp_bo", cs, "min", repeat_designs=repeat, acquisition="ucb", k_conf=3.0)
    run, repeats = set(), 0
    for iteration in range(3):
        fresh = sum(1 for p in cs.points[cs.mask].round(12) if tuple(p) not in run)
        X = strategy.propose(8, np.random.default_rng([0, iteration, 0]))
        again = len(run & {tuple(x) for x in X.round(12)})
        if not repeat:
            assert again == 0 and len(X) == min(8, fresh)
        repeats += again
        run |= {tuple(x) for x in X.round(12)}
        strategy.tell(X, ((X - 0.3) ** 2).sum(axis=1))  # a sharp, known optimum: ucb returns to it
        strategy.update(np.random.default_rng([0, iteration, 1]))
    if repeat:
        assert repeats > 0  # allowed to, ucb goes back to the known optimum


# -- the fit memo (codesign.outer.fitmemo): a replay recalls what a fit found -------------------------------

class CountingMemo(dict):
    """A memo that counts what it is asked and told."""

    def __init__(self):
        super().__init__()
        self.recalled = 0

    def get(self, key, default=None):
        self.recalled += key in self
        return super().get(key, default)


def fitted_state(model):
    return {k: np.array(v, copy=True) for k, v in vars(model).items() if k.endswith("_") and v is not None}


@pytest.mark.parametrize("kind", ["gp", "classifier"])
def test_a_recalled_fit_is_the_fit_and_the_random_stream_moves_on_alike(kind):
    rng = np.random.default_rng(4)
    X = rng.uniform(size=(14, 2))
    y = np.sin(5 * X[:, 0]) + X[:, 1] ** 2
    ok = X[:, 0] + 0.3 * X[:, 1] < 0.8

    def fit(memo, stream):
        if kind == "gp":
            return GaussianProcess(restarts=3, memo=memo).fit(X, y, np.full(14, 1e-3), stream)
        return FeasibilityClassifier(restarts=2, memo=memo).fit(X, ok, stream)

    memo = CountingMemo()
    plain_stream, first_stream, again_stream = (np.random.default_rng(9) for _ in range(3))
    plain = fit(None, plain_stream)
    first = fit(memo, first_stream)
    assert memo.recalled == 0 and len(memo) == 1
    again = fit(memo, again_stream)
    assert memo.recalled == 1 and len(memo) == 1
    for model in (first, again):
        state = fitted_state(model)
        assert state.keys() == fitted_state(plain).keys()
        for name, value in fitted_state(plain).items():
            np.testing.assert_array_equal(state[name], value, err_msg=name)  # bit for bit
    # the restarts were drawn on a recall too: what the stream gives next is the same
    assert plain_stream.uniform() == first_stream.uniform() == again_stream.uniform()
    # other data is another key
    other = GaussianProcess(memo=memo).fit(X, y + 1.0, np.full(14, 1e-3)) if kind == "gp" else \
        FeasibilityClassifier(memo=memo).fit(X, ~ok)
    assert len(memo) == 2 and fitted_state(other)


# ---------------------------------------------------------------------- Latin hypercube search (the baseline)
def test_lhs_search_batches_are_latin_hypercubes_drawn_from_the_seed():
    cs = bowl_space()
    s = make_strategy("lhs_search", cs, "min")
    X = s.propose(10, propose_rng(3, 0))
    U = cs.to_unit(X)
    for k in range(cs.d):  # one point in each of the 10 strata of every axis, anywhere inside it
        np.testing.assert_array_equal(np.sort(np.floor(U[:, k] * 10)), np.arange(10))
    assert not np.isin(X[:, 0], cs.axes[0]).all()  # off the grid: a continuous optimum is reachable
    np.testing.assert_array_equal(X, s.propose(10, propose_rng(3, 0)))  # pure, the seed picks it
    assert not np.allclose(X, s.propose(10, propose_rng(4, 0)))
    s.tell(X, bowl(X))
    s.update(update_rng(3, 0))
    assert not np.allclose(s.propose(10, propose_rng(3, 1)), X)  # a new hypercube every batch


def test_lhs_search_keeps_the_best_observed_design_and_never_reduces():
    for sense, sign in (("min", 1.0), ("max", -1.0)):
        cs = bowl_space()
        s = LatinHypercubeSearch(cs, sense)
        seen = []
        for it in range(3):
            X = s.propose(8, propose_rng(0, it))
            s.exclude(X[:1])  # a failure teaches it nothing, costs it nothing
            s.tell(X[1:], sign * bowl(X[1:]))
            seen.append(X[1:])
            summary = s.update(update_rng(0, it))
        seen = np.vstack(seen)
        best = seen[np.argmin(bowl(seen))]
        np.testing.assert_allclose([summary.best_point["span"], summary.best_point["mass"]], best, rtol=1e-12)
        assert summary.predicted_J == pytest.approx(sign * bowl(best[None, :])[0], rel=1e-12)
        assert summary.reduced_percent == 0.0 and cs.mask.all() and summary.predicted_sd == 0.0
        mean, var = s.predict(seen)  # the nearest-neighbour surface gives each design its own J
        np.testing.assert_allclose(mean, sign * bowl(seen), rtol=1e-12)
        assert np.all(var == 0.0)


def test_lhs_search_on_discrete_axes_and_on_the_grid():
    cs = CandidateSet(("span", "blades"), [0.0, 2.0], [1.0, 6.0], points_per_axis=11, values=[None, range(2, 7)])
    X = make_strategy("lhs_search", cs, "min").propose(12, np.random.default_rng(0))
    assert set(X[:, 1]) <= {2.0, 3.0, 4.0, 5.0, 6.0} and len(set(X[:, 1])) == 5
    s = make_strategy("lhs_search", cs, "min", on_grid=True)
    s.exclude(cs.points[:3])
    X = s.propose(12, np.random.default_rng(0))
    idx = cs.nearest(X)
    np.testing.assert_array_equal(cs.points[idx], X)
    assert len(set(idx)) == 12 and not s.excluded[idx].any()
    with pytest.raises(ValueError, match="^on_grid: "):
        make_strategy("lhs_search", cs, "min", on_grid="yes")
    with pytest.raises(ValueError, match="no successful episodes"):
        s.update(np.random.default_rng(0))
