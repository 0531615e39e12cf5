"""Success intervals and the paired sign test, against values worked out by hand."""

from math import comb

import pytest

from grasp.significance import paired_comparison, pooled, wilson_interval


def records(successes):
    return [{"trial": k, "shake_success": bool(s), "lift_success": True}
            for k, s in enumerate(successes)]


def test_the_sign_test_counts_only_the_draws_the_two_split():
    first = records([1, 1, 0, 1, 0, 1])
    second = records([0, 1, 0, 0, 1, 0])
    c = paired_comparison(first, second, "shake", "learned", "rules")
    assert (c.trials, c.won, c.lost) == (6, 3, 1)
    # Two-sided exact binomial, 3 of 4 at one half: 2 * P(X <= 1) = 2 * (1 + 4) / 16.
    assert c.p_value == pytest.approx(2 * 5 / 16)
    # Lift succeeded everywhere for both: nothing to tell them apart.
    lift = paired_comparison(first, second, "lift")
    assert (lift.won, lift.lost, lift.p_value) == (0, 0, 1.0)


def test_draws_are_matched_by_trial_number_not_by_position():
    first = records([1, 0, 1])
    second = list(reversed(records([0, 0, 1])))
    c = paired_comparison(first, second)
    assert (c.won, c.lost) == (1, 0)


def test_pooled_draws_take_one_test():
    a = paired_comparison(records([1] * 10 + [0] * 10), records([0] * 10 + [0] * 10))
    b = paired_comparison(records([1] * 10 + [0] * 7), records([0] * 10 + [1] * 7))
    total = pooled([a, b])
    assert (total.trials, total.won, total.lost) == (37, 20, 7)
    # 20 won against 7 lost: 2 * sum_{k <= 7} C(27, k) / 2^27, by hand.
    assert total.p_value == pytest.approx(2 * sum(comb(27, k) for k in range(8)) / 2**27)
    assert total.p_value < 0.05


@pytest.mark.parametrize("successes, trials, low, high", [
    (5, 10, 0.2366, 0.7634), (0, 10, 0.0, 0.2775), (10, 10, 0.7225, 1.0),
    (19, 20, 0.7639, 0.9911)])
def test_wilson_interval_matches_worked_values(successes, trials, low, high):
    lo, hi = wilson_interval(successes, trials)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)
