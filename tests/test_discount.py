"""DelayedDiscount against the definition of Phi_D (brute-force sums over compositions)."""

import itertools
import math

import numpy as np
import pytest

from sb3_delayed import DelayedDiscount


def brute_force_phi(gammas, t):
    """Phi_D(t) = sum over (a_0..a_D) in N^(D+1) with sum t of prod_d gamma_d^a_d."""
    total = 0.0
    for exponents in itertools.product(range(t + 1), repeat=len(gammas)):
        if sum(exponents) == t:
            total += math.prod(g**a for g, a in zip(gammas, exponents, strict=True))
    return total


@pytest.mark.parametrize("gammas", [[0.9], [0.9, 0.7], [0.95, 0.6, 0.8], [0.5, 0.99, 0.7, 0.85]])
def test_phi_matches_enumeration_of_compositions(gammas):
    table = DelayedDiscount(gammas).phi(7)
    assert table.shape == (len(gammas), 7)
    for d in range(len(gammas)):
        for t in range(7):
            assert table[d, t] == pytest.approx(brute_force_phi(gammas[: d + 1], t), rel=1e-13)


def test_phi_identities():
    gammas = np.array([0.97, 0.9, 0.8, 0.95])
    discount = DelayedDiscount(gammas)
    table = discount.phi(50)
    # Phi_0(t) = gamma_0^t and Phi_d(0) = 1
    np.testing.assert_allclose(table[0], gammas[0] ** np.arange(50), rtol=1e-13)
    np.testing.assert_array_equal(table[:, 0], 1.0)
    # recurrence Phi_d(t) = Phi_{d-1}(t) + gamma_d Phi_d(t-1)
    np.testing.assert_allclose(table[1:, 1:], table[:-1, 1:] + gammas[1:, None] * table[1:, :-1], rtol=1e-13)
    # one-step decomposition Phi_D(t) = sum_{d<=D} gamma_d Phi_d(t-1)
    for d in range(4):
        np.testing.assert_allclose(table[d, 1:], gammas[: d + 1] @ table[: d + 1, :-1], rtol=1e-13)


def test_mass_and_level_masses():
    gammas = [0.9, 0.8, 0.85]
    discount = DelayedDiscount(gammas)
    expected = np.cumprod([1 / (1 - g) for g in gammas])
    np.testing.assert_allclose(discount.level_masses(), expected, rtol=1e-13)
    # the truncated sum of Phi_d(t) (tail below 1e-30 after 2000 steps)
    np.testing.assert_allclose(discount.phi(2000).sum(axis=1), expected, rtol=1e-12)
    weighted = DelayedDiscount(gammas, weights=[0.5, -1.0, 2.0])
    assert weighted.mass() == pytest.approx(0.5 * expected[0] - expected[1] + 2 * expected[2], rel=1e-13)
    assert discount.mass() == pytest.approx(expected[-1], rel=1e-13)


@pytest.mark.parametrize("delay", [0, 1, 4])
def test_equal_discounts_are_negative_binomial(delay):
    gamma = 0.93
    table = DelayedDiscount([gamma] * (delay + 1)).phi(60)
    t = np.arange(60)
    expected = np.array([math.comb(int(k) + delay, delay) for k in t]) * gamma**t
    np.testing.assert_allclose(table[delay], expected, rtol=1e-12)
    if delay > 0:  # the mode moves right
        assert np.argmax(table[delay]) > 0


def test_weights_eta_and_shift():
    discount = DelayedDiscount([0.9, 0.7, 0.8], weights=[1.0, -0.5, 2.0])
    np.testing.assert_allclose(discount.eta(30), np.array([1.0, -0.5, 2.0]) @ discount.phi(30), rtol=1e-14)
    default = DelayedDiscount([0.9, 0.7, 0.8])
    np.testing.assert_array_equal(default.weights, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(default.eta(10), default.phi(10)[-1])
    # f^n(eta)(t) = eta(t + n), and its weights are Gamma^n w
    for n in (0, 1, 5):
        shifted = discount.shifted(n)
        np.testing.assert_allclose(shifted.eta(20), discount.eta(20 + n)[n:], rtol=1e-12)
        np.testing.assert_allclose(
            shifted.weights, np.linalg.matrix_power(discount.gamma_matrix, n) @ discount.weights
        )


def test_gamma_matrix():
    gammas = [0.9, 0.7, 0.8]
    expected = np.array([[0.9, 0.9, 0.9], [0.0, 0.7, 0.7], [0.0, 0.0, 0.8]])
    discount = DelayedDiscount(gammas)
    np.testing.assert_array_equal(discount.gamma_matrix, expected)
    np.testing.assert_allclose(discount.gamma_power(3), expected @ expected @ expected)
    assert discount.delay == 2 and discount.n_levels == 3
    # <1, Gamma^t w> = eta(t): the instantaneous weight of step t
    steps = [np.sum(discount.gamma_power(t) @ discount.weights) for t in range(10)]
    np.testing.assert_allclose(steps, discount.eta(10), rtol=1e-13)


@pytest.mark.parametrize(
    "gammas, match",
    [
        ([], "at least one"),
        ([0.9, 1.0], r"gammas\[1\]"),
        ([0.0], r"gammas\[0\]"),
        ([-0.5, 0.9], r"gammas\[0\]"),
        ([1.5], r"gammas\[0\]"),
        ([0.9, float("nan")], "finite"),
        ([float("inf")], "finite"),
        (["a"], "gammas"),
    ],
)
def test_bad_gammas_raise(gammas, match):
    with pytest.raises(ValueError, match=match):
        DelayedDiscount(gammas)


@pytest.mark.parametrize(
    "weights, match", [([1.0], "length"), ([1.0, 2.0, 3.0], "length"), ([1.0, np.nan], "finite")]
)
def test_bad_weights_raise(weights, match):
    with pytest.raises(ValueError, match=f"weights.*{match}"):
        DelayedDiscount([0.9, 0.8], weights=weights)


def test_bad_horizons_raise():
    discount = DelayedDiscount([0.9, 0.8])
    with pytest.raises(ValueError, match="horizon"):
        discount.phi(-1)
    with pytest.raises(ValueError, match="n must be"):
        discount.gamma_power(-2)
    assert discount.phi(0).shape == (2, 0)


def test_toward_geometric_weights_give_a_decreasing_eta_near_the_target():
    # the numbers of SPEC section 8: gamma 0.99, target 0.995, over t < 400
    deviations = {}
    for delay in (3, 5, 7):
        discount = DelayedDiscount.toward_geometric(0.99, 0.995, delay)
        delta = 1 - 0.99 / 0.995
        assert np.allclose(discount.weights, (1 - delta) * delta ** np.arange(delay + 1))
        assert np.allclose(discount.gammas, 0.99)
        assert np.all(np.diff(discount.eta(400)) < 0)
        deviations[delay] = discount.geometric_deviation(0.995, 400)
    assert 0.14 < deviations[3] < 0.15 and 0.017 < deviations[5] < 0.018 and 0.0012 < deviations[7] < 0.0013
    # the untruncated series is exactly the target geometric discount
    delta = 1 - 0.9 / 0.95
    series = sum((1 - delta) * delta**k * DelayedDiscount([0.9] * (k + 1), None).eta(30) for k in range(60))
    assert np.allclose(series, 0.95 ** np.arange(30), rtol=1e-10)
    # delay 0: the geometric discount gamma, scaled by 1 - delta
    geometric = DelayedDiscount.toward_geometric(0.9, 0.95, 0)
    assert np.allclose(geometric.eta(5), (1 - delta) * 0.9 ** np.arange(5))


@pytest.mark.parametrize(
    "args, match",
    [((0.99, 0.98, 3), "larger than gamma"), ((0.99, 1.0, 3), "inside"), ((0.99, 0.995, -1), "delay")],
)
def test_toward_geometric_bad_arguments(args, match):
    with pytest.raises(ValueError, match=match):
        DelayedDiscount.toward_geometric(*args)


def test_shifted_weights_rows_are_the_shifted_criteria_at_one_mass():
    discount = DelayedDiscount([0.99, 0.98, 0.95], [0.2, 0.0, 1.0])
    rows = discount.shifted_weights(300)
    np.testing.assert_allclose(rows[0], discount.weights, rtol=1e-15)
    masses = discount.level_masses()
    for n in (1, 7, 120, 299):
        shifted = discount.shifted(n).weights
        np.testing.assert_allclose(rows[n], shifted * discount.mass() / (shifted @ masses), rtol=1e-10)
        np.testing.assert_allclose(rows[n] @ masses, discount.mass(), rtol=1e-12)
    # signed weights: the factor stays positive (the sign of shifted(n) is kept) and away from 0, where
    # sum_d c_d m_d itself crosses 0 (here between n = 100 and 150)
    signed = DelayedDiscount([0.99, 0.99], [1.0, -0.005])
    rows = signed.shifted_weights(200)
    for n in (0, 100, 150, 199):
        shifted = signed.shifted(n).weights
        np.testing.assert_allclose(
            rows[n] / np.abs(rows[n]).max(), shifted / np.abs(shifted).max(), rtol=1e-9
        )
        assert np.abs(rows[n]) @ signed.level_masses() == pytest.approx(signed.mass())
    # for equal gammas the default's shifted weights are proportional to (1 + 0.1 n, 0.1)
    default = DelayedDiscount([0.99, 0.99], [1.0, 0.1]).shifted_weights(60)
    np.testing.assert_allclose(default[50] / default[50, 1], [(1 + 0.1 * 50) / 0.1, 1.0], rtol=1e-10)
    with pytest.raises(ValueError, match="positive criterion mass"):
        DelayedDiscount([0.9, 0.9], [1.0, -1.0]).shifted_weights(3)
    with pytest.raises(ValueError, match="horizon"):
        discount.shifted_weights(0)


def test_time_consistency_rise_mean_delay_and_matched_gamma():
    assert DelayedDiscount([0.99]).is_time_consistent()
    assert DelayedDiscount([0.99, 0.95], [1.0, 0.0]).is_time_consistent()  # level 0 only: geometric
    assert not DelayedDiscount([0.99, 0.99], [1.0, 0.1]).is_time_consistent()
    assert DelayedDiscount([0.99, 0.99], [1.0, 0.1]).rises() and DelayedDiscount([0.99, 0.99], [0, 1]).rises()
    assert not DelayedDiscount([0.99]).rises() and not DelayedDiscount([0.9, 0.9], [1.0, 0.1]).rises()
    assert not DelayedDiscount.toward_geometric(0.99, 0.995, 3).rises()
    # Phi_1 with gammas 0.99: a sum of two geometric delays of mean 99 each (SPEC section 8)
    phi_1 = DelayedDiscount([0.99, 0.99], [0.0, 1.0])
    assert phi_1.mean_delay() == pytest.approx(198.0)
    eta = phi_1.eta(20_000)
    assert phi_1.mean_delay() == pytest.approx(np.arange(20_000) @ eta / eta.sum(), rel=1e-6)
    assert phi_1.matched_gamma() == pytest.approx(198 / 199)
    default = DelayedDiscount([0.99, 0.99], [1.0, 0.1])
    assert default.mean_delay() == pytest.approx((100 * 99 + 1000 * 198) / 1100)
    assert DelayedDiscount([0.9]).matched_gamma() == pytest.approx(0.9)
