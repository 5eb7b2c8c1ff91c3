"""Tests of loss-adjusted exploration and ε-greedy (dissertation, chapter 6)."""

import math

import numpy as np
import pytest

from drake_manip.rl.exploration import EpsilonGreedy, LossAdjustedExploration, lae_f


def test_lae_f_at_known_points():
    assert lae_f(0.0) == 0.0
    # α = 0.5, σ = 0.33: at L = 0.66, |αL|/σ = 1 and f = (1 − e⁻¹)/(1 + e⁻¹) = tanh(½).
    assert lae_f(0.66) == pytest.approx((1 - math.exp(-1)) / (1 + math.exp(-1))) == pytest.approx(math.tanh(0.5))
    assert lae_f(-0.66) == lae_f(0.66)
    assert lae_f(100.0) > 1 - 1e-12 and lae_f(1e9) == 1.0
    assert lae_f(0.1) < lae_f(0.2) < lae_f(0.4)
    assert lae_f(0.66, sigma=0.66) == pytest.approx(math.tanh(0.25))


def test_lae_update_is_a_beta_average_over_the_mean_of_the_last_ten_losses():
    lae = LossAdjustedExploration(initial_rate=0.5)
    assert lae.step(0.4) == pytest.approx(0.25 * lae_f(0.4) + 0.75 * 0.5)
    expected = lae.rate
    losses = [0.4]
    for loss in np.linspace(1.0, 0.1, 11):
        losses.append(loss)
        expected = 0.25 * lae_f(np.mean(losses[-10:])) + 0.75 * expected
        assert lae.step(loss) == pytest.approx(expected)


def test_exploration_rate_goes_down_as_losses_shrink():
    lae = LossAdjustedExploration(initial_rate=0.5)
    for _ in range(20):
        lae.step(2.0)
    high = lae.rate
    rates = [lae.step(loss) for loss in np.geomspace(2.0, 1e-3, 40)]
    assert high > 0.9
    assert all(b < a for a, b in zip(rates, rates[1:]))
    assert rates[-1] < 0.05


def test_explore_draws_once_and_follows_the_rate():
    lae = LossAdjustedExploration(initial_rate=0.3)
    rng, reference = np.random.default_rng(7), np.random.default_rng(7)
    decisions = [lae.explore(rng) for _ in range(4000)]
    assert decisions == [x < 0.3 for x in reference.random(4000)]  # exactly one draw each, ξ < E
    assert np.mean(decisions) == pytest.approx(0.3, abs=0.03)


def test_lae_state_round_trip():
    lae = LossAdjustedExploration()
    for loss in (0.5, 0.3, 0.2):
        lae.step(loss)
    copy = LossAdjustedExploration()
    copy.load_state_dict(lae.state_dict())
    assert copy.rate == lae.rate
    assert copy.step(0.1) == lae.step(0.1)
    with pytest.raises(ValueError, match="at most 10"):
        copy.load_state_dict({"rate": 0.5, "losses": np.zeros(11)})
    with pytest.raises(ValueError, match="finite"):
        lae.step(float("nan"))


def test_epsilon_greedy_decays_to_its_floor_and_round_trips():
    eps = EpsilonGreedy(start=0.5, end=0.1, decay=0.99)
    assert eps.rate == 0.5
    assert eps.step() == pytest.approx(0.5 * 0.99)
    for _ in range(99):
        eps.step(0.7)  # the loss is ignored
    assert eps.rate == pytest.approx(0.5 * 0.99**100)
    for _ in range(1000):
        eps.step()
    assert eps.rate == 0.1
    copy = EpsilonGreedy(start=0.5, end=0.1, decay=0.99)
    copy.load_state_dict(eps.state_dict())
    assert copy.steps == 1100 and copy.rate == eps.rate
    assert [EpsilonGreedy(1.0, 1.0).explore(np.random.default_rng(0)) for _ in range(5)] == [True] * 5
    with pytest.raises(ValueError, match="end <= start"):
        EpsilonGreedy(start=0.1, end=0.5)
