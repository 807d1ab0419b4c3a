"""The predictability model's predictor looks exactly delay + 1 periods ahead of the newest
reading it is given, and knows the taught path up to the period it predicts."""

import numpy as np
import pytest

from grind_mjx.evaluation.predictability import prediction_miss

EPISODES, PERIODS, HISTORY = 64, 400, 4


def _walks(rng, count=EPISODES):
    return np.cumsum(rng.normal(size=(count, PERIODS)), axis=1)


@pytest.mark.parametrize("delay", [0, 1, 2])
def test_a_random_walk_is_missed_by_its_steps_since_the_newest_reading(delay):
    """A random walk's best prediction is its newest seen value: h = delay + 1 unit steps
    unknown, mean |miss| = sqrt(2 / pi) sqrt(h)."""
    rng = np.random.default_rng(delay)
    flat = np.zeros((EPISODES, PERIODS))
    miss, t = prediction_miss((_walks(rng), flat), (_walks(rng), flat), delay, HISTORY, 25,
                              0.0, rng)
    assert t[0] == 25 + 1 and miss.shape == (len(t), EPISODES)
    expected = np.sqrt(2 / np.pi) * np.sqrt(delay + 1)
    assert np.mean(np.abs(miss)) == pytest.approx(expected, rel=0.05)


def test_a_push_that_follows_the_taught_path_is_predicted_from_the_path():
    """The path's z up to the predicted period is known, so a push made of it is predicted
    exactly, however late the sensor; noise on the readings does not change that."""
    rng = np.random.default_rng(3)
    fit_path, path = _walks(rng), _walks(rng)
    miss, _ = prediction_miss((fit_path + 2.0, fit_path), (path - 1.0, path), 2, HISTORY, 25,
                              0.0, rng)
    assert np.max(np.abs(miss)) < 1e-6
    noisy, _ = prediction_miss((fit_path, fit_path), (path, path), 2, HISTORY, 25, 0.05, rng)
    assert np.mean(np.abs(noisy)) < 0.05
