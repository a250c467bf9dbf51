"""The seeded first batch and the failure-aware outer loop (issue 17, items 4 and 2), on synthetic
functions: no FMU, no episode."""
import math
import pathlib

import numpy as np
import pytest
from scipy.optimize import approx_fprime
from scipy.special import ndtri

from codesign.figures import plot_response_surfaces
from codesign.outer import (CandidateSet, FeasibilityClassifier, GaussianProcess, local_penalisation_batch,
                            make_strategy, maximin_batch, maximin_latin_hypercube, smallest_distance)
from codesign.replay import OuterIteration


def grid(points_per_axis=21):
    return CandidateSet(["a", "b"], [0.0, 0.0], [1.0, 1.0], points_per_axis)


# ---------------------------------------------------------------- item 4: the seed draws the first batch
def test_the_seed_draws_the_first_batch_and_reproduces_it():
    batches = {}
    for seed in (1, 2):
        strategy = make_strategy("gp_bo", grid(), "min")
        batches[seed] = strategy.propose(4, np.random.default_rng([seed, 0, 0]))
        again = make_strategy("gp_bo", grid(), "min").propose(4, np.random.default_rng([seed, 0, 0]))
        np.testing.assert_array_equal(batches[seed], again)  # one seed twice: bit-identical
    assert not np.array_equal(batches[1], batches[2])
    # the deterministic greedy design is still there, and the seed does not move it
    old = [make_strategy("gp_bo", grid(), "min", initial_design="maximin").propose(4, np.random.default_rng(s))
           for s in (1, 2)]
    np.testing.assert_array_equal(old[0], old[1])
    np.testing.assert_array_equal(old[0], grid().points[maximin_batch(grid().unit, 4)])


def test_the_seeded_first_batch_fills_the_space():
    C = grid().unit
    bound = 0.2  # 8 points in the unit square: a maximin design reaches about 0.5, uniform draws about 0.1
    designs = [maximin_latin_hypercube(C, 8, np.random.default_rng(seed)) for seed in range(20)]
    for idx in designs:
        assert len(set(idx.tolist())) == 8
        assert smallest_distance(C[idx]) >= bound
        for k in range(2):  # a Latin hypercube sees the whole range of every variable
            assert np.ptp(C[idx, k]) >= 0.75 and len(np.unique(C[idx, k])) >= 7
    assert len({tuple(i) for i in map(tuple, designs)}) == 20  # every seed its own design
    random_designs = [np.random.default_rng(seed).choice(len(C), 8, replace=False) for seed in range(200)]
    failing = np.mean([smallest_distance(C[idx]) < bound for idx in random_designs])
    assert failing >= 0.8  # the bound tells a space-filling design from a random one


def test_the_seeded_first_batch_keeps_away_from_existing_points_and_small_pools():
    C = grid(11).unit
    existing = np.array([[0.5, 0.5]])
    idx = maximin_latin_hypercube(C, 6, np.random.default_rng(0), existing_unit=existing)
    assert smallest_distance(C[idx], existing) >= 0.2
    np.testing.assert_array_equal(maximin_latin_hypercube(C[:3], 5, np.random.default_rng(0)), [0, 1, 2])
    with pytest.raises(ValueError, match="starts"):
        maximin_latin_hypercube(C, 3, np.random.default_rng(0), starts=0)


# ---------------------------------------------------------------- item 2: P(design fails)
def disc_data(n, seed):
    X = np.random.default_rng(seed).uniform(size=(n, 2))
    return X, np.linalg.norm(X - 0.5, axis=1) < 0.3


def test_classifier_marginal_likelihood_gradient_matches_finite_differences():
    X, ok = disc_data(25, 3)
    c = FeasibilityClassifier()
    diff2 = (X[:, None, :] - X[None, :, :]) ** 2
    y = np.where(ok, 1.0, -1.0)
    for theta in (np.array([0.5, math.log(0.3), math.log(0.2)]), np.array([4.0, math.log(0.1), math.log(0.6)])):
        _, grad = c._negative_log_Z(theta, diff2, y, 0.3)
        numeric = approx_fprime(theta, lambda t: c._negative_log_Z(t, diff2, y, 0.3)[0], 1e-6)
        np.testing.assert_allclose(grad, numeric, rtol=1e-3, atol=1e-4)


def test_classifier_recovers_a_feasible_disc():
    X, ok = disc_data(60, 0)
    c = FeasibilityClassifier().fit(X, ok, np.random.default_rng(1))
    G = grid(41).unit
    r = np.linalg.norm(G - 0.5, axis=1)
    P = c.probability(G)
    assert np.mean((P > 0.5) == (r < 0.3)) >= 0.93
    assert P[r < 0.2].min() >= 0.8 and P[r > 0.42].max() <= 0.3
    np.testing.assert_allclose(np.exp(c.log_probability(G)), P, rtol=1e-12)
    assert c.hyperparameters["n_failed"] == int((~ok).sum())
    with pytest.raises(ValueError, match="at least one succeeded and one failed"):
        FeasibilityClassifier().fit(X, np.ones(len(X), bool))


def bowl(X):
    """Lowest at (0.8, 0.5), inside the failure region."""
    X = np.atleast_2d(X)
    return (X[:, 0] - 0.8) ** 2 + 0.5 * (X[:, 1] - 0.5) ** 2


def succeeds(X):
    """Designs fail beyond a curved boundary near a = 0.62; the feasible optimum is the grid node (0.6, 0.5)."""
    X = np.atleast_2d(X)
    return X[:, 0] + 0.3 * (X[:, 1] - 0.5) ** 2 < 0.62


def test_feasibility_weighting_keeps_the_batch_out_of_a_known_failure_region():
    rng = np.random.default_rng(5)
    X = rng.uniform(size=(30, 2))
    ok = succeeds(X)
    gp = GaussianProcess(restarts=1).fit(X[ok], bowl(X[ok]), rng=np.random.default_rng(0))
    clf = FeasibilityClassifier().fit(X, ok, np.random.default_rng(0))
    C = grid().unit
    kw = dict(acquisition="ei", rng=np.random.default_rng(0))
    plain = local_penalisation_batch(gp, C, 6, "min", bowl(X[ok]).min(), **kw)
    weighted = local_penalisation_batch(gp, C, 6, "min", bowl(X[ok]).min(), log_weight=clf.log_probability(C),
                                        **{**kw, "rng": np.random.default_rng(0)})
    deep = C[:, 0] > 0.7  # well inside the failure region
    assert deep[plain].sum() >= 3  # EI alone goes where the extrapolated J is best
    assert deep[weighted].sum() == 0
    with pytest.raises(ValueError, match="log_weight"):
        local_penalisation_batch(gp, C, 2, "min", 0.0, log_weight=np.zeros(3))


def synthetic_loop(seed, feasibility, iterations=4, batch=6, acquisition="variance", batch_above=0.0, seen=None):
    cs = grid()
    strategy = make_strategy("gp_bo", cs, "min", feasibility=feasibility, acquisition=acquisition, restarts=1,
                             batch_above=batch_above)
    failed, run = 0, np.zeros(len(cs.points), bool)
    for it in range(iterations):
        P = strategy.feasibility(cs.points)  # P(success) at every candidate when the batch is proposed
        X = strategy.propose(batch, np.random.default_rng([seed, it, 0]))
        chosen = [int(np.argmin(((cs.points - x) ** 2).sum(axis=1))) for x in X]
        if seen is not None and P is not None:
            seen.append((P, chosen, cs.mask & ~run))  # a batch takes designs not yet run
        run[chosen] = True
        ok = succeeds(X)
        failed += int((~ok).sum())
        strategy.exclude(X[~ok])
        strategy.tell(X[ok], bowl(X[ok]))
        summary = strategy.update(np.random.default_rng([seed, it, 1]))
    return strategy, summary, failed


def test_a_failure_aware_loop_spends_fewer_failed_episodes_and_keeps_the_feasible_optimum():
    truth = succeeds(grid().points)
    optimum = int(np.argmin(np.where(truth, bowl(grid().points), np.inf)))
    np.testing.assert_allclose(grid().points[optimum], [0.6, 0.5])
    deep = grid().points[:, 0] >= 0.8
    with_model, without = [], []
    for seed in range(4):
        strategy, summary, failed = synthetic_loop(seed, True)
        with_model.append(failed)
        without.append(synthetic_loop(seed, False)[2])
        mask = strategy.candidates.mask
        assert mask[optimum], seed  # the reduction never drops the true feasible optimum
        assert (~mask[deep]).mean() >= 0.8, seed  # and drops most of the confidently infeasible candidates
        record = summary.model["feasibility"]
        assert record["n_failed"] == failed and record["infeasible_below"] == 0.025
        assert strategy.feasibility(grid().points)[deep].mean() < 0.1
    assert all(a <= b for a, b in zip(with_model, without)), (with_model, without)
    assert sum(with_model) <= 0.85 * sum(without), (with_model, without)


def test_a_batch_above_a_probability_takes_only_designs_likely_to_succeed_and_fails_less():
    above, weighted = [], []
    for seed in range(4):
        seen = []
        above.append(synthetic_loop(seed, True, batch_above=0.5, seen=seen)[2])
        weighted.append(synthetic_loop(seed, True)[2])
        assert seen, seed
        for P, chosen, open_designs in seen:
            pool = np.flatnonzero(open_designs)
            if (P[pool] >= 0.5).sum() >= len(chosen):
                assert (P[chosen] >= 0.5).all(), seed
            else:  # too few likely ones: the most likely of the reduced space
                assert P[chosen].min() >= np.sort(P[pool])[-len(chosen)], seed
    assert all(a <= b for a, b in zip(above, weighted)), (above, weighted)
    assert sum(above) <= 0.75 * sum(weighted), (above, weighted)  # measured 36 against 61


def test_without_failures_the_model_changes_nothing():
    runs = []
    for feasibility in (True, False):
        cs = grid()
        strategy = make_strategy("gp_bo", cs, "min", feasibility=feasibility, restarts=1)
        record = []
        for it in range(3):
            X = strategy.propose(6, np.random.default_rng([7, it, 0]))
            strategy.tell(X, bowl(X))
            record.append((X, strategy.update(np.random.default_rng([7, it, 1])).to_dict(), cs.mask.copy()))
        assert strategy.feasibility(cs.points) is None
        runs.append(record)
    for (X1, s1, m1), (X2, s2, m2) in zip(*runs):
        np.testing.assert_array_equal(X1, X2)
        np.testing.assert_array_equal(m1, m2)
        assert s1 == s2 and "feasibility" not in s1["model"]


def test_feasibility_settings_are_checked():
    for name, value, word in (("infeasible_below", 0.5, "infeasible_below"), ("feasibility", 1, "feasibility"),
                              ("batch_above", 1.5, "batch_above"), ("batch_above", "half", "batch_above"),
                              ("initial_design", "sobol", "initial_design"), ("initial_starts", 0, "initial_starts")):
        with pytest.raises(ValueError, match=word):
            make_strategy("gp_bo", grid(), "min", **{name: value})


@pytest.mark.parametrize("d", [1, 2])
def test_the_response_surface_figure_draws_the_learned_boundary(tmp_path, d):
    from codesign.scenario import load_scenario

    names, lower, upper = ("x_cm", "K_A")[:d], (0.42, 0.4)[:d], (0.5, 1.2)[:d]
    cs = CandidateSet(names, lower, upper, 21)
    U = cs.unit
    P = 1.0 / (1.0 + np.exp(20.0 * (U[:, 0] - 0.6)))  # fails beyond 60 % of the first range
    mean = ((U - 0.3) ** 2).sum(1)
    scenario = load_scenario(pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "quick.toml")
    scenario.design = type(scenario.design)(names, ("plant",) * d, lower, upper, (("1", 1.0),) * d)
    lines = {}
    flat = np.full(cs.size, 0.8)  # one failure among many successes: a failure rate, no boundary
    for feasible in (None, flat, P):
        it = OuterIteration(iteration=1, candidates=cs, mean=mean, var=np.full(mean.size, 1e-3),
                            mask=np.ones(cs.size, bool), best=cs.points[int(np.argmin(mean))],
                            predicted_J=float(mean.min()), predicted_sd=0.03, reduced_percent=0.0,
                            ok_points=cs.points[[0, 5]], ok_J=mean[[0, 5]], failed_points=cs.points[[-1]],
                            earlier_points=cs.points[[]], next_batch=None, feasible=feasible)
        fig = plot_response_surfaces([it], scenario)
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert any("learned failure boundary" in label for label in labels) == (feasible is P)
        lines[feasible is P] = len(fig.axes[0].collections) + len(fig.axes[0].lines)
        fig.savefig(tmp_path / "surface.png")
        assert (tmp_path / "surface.png").stat().st_size > 10000
    assert lines[True] > lines[False]  # the boundary is drawn


def test_the_quick_study_seed_changes_its_first_batch():
    from codesign.scenario import load_scenario
    from codesign.study import outer_strategy, propose_batch

    scenario = load_scenario(pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "quick.toml")
    batches = {}
    for seed in (1, 2, 1):
        scenario.outer.seed = seed
        batch = propose_batch(outer_strategy(scenario), scenario, 0)
        assert batches.setdefault(seed, batch) == batch  # the same seed: the same batch, bit for bit
    assert batches[1] != batches[2] and len(batches[1]) == scenario.outer.batch_size


def test_ep_settles_where_damped_parallel_sweeps_cycle(monkeypatch):
    """240 designs of a simultaneous square-wave study (10 failed; unit cube) at hyperparameters its fit
    reached: damped parallel EP at a fixed damping swings log Z by +-4e-4 nats every sweep there, never
    within the tolerance, and the hyperparameter fit then spins on a noisy objective.  Halving the damping
    when log Z swings back and forth settles it: stopping a sweep later changes nothing."""
    import codesign.outer.feasibility as feasibility

    data = np.loadtxt(pathlib.Path(__file__).parent / "data" / "feasibility_cycle.csv", delimiter=",", skiprows=1)
    X, y = data[:, :4], np.where(data[:, 4] > 0, 1.0, -1.0)
    m = float(ndtri((np.sum(y > 0) + 1.0) / (y.size + 2.0)))
    lengthscales = np.array([0.663, 8.801, 7.793, 0.184])
    K = 20.261 * np.exp(-0.5 * (((X[:, None, :] - X[None, :, :]) / lengthscales) ** 2).sum(-1))
    ends = []
    for sweeps in (300, 301):
        monkeypatch.setattr(feasibility, "_EP_SWEEPS", sweeps)
        ends.append(FeasibilityClassifier._ep(K, y, m)[3])
    assert abs(ends[0] - ends[1]) < 1e-9
