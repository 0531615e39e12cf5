"""Success rates and how two policies compare on the same trials, with scipy's exact tests.

- `wilson_interval`: the Wilson score interval of a success rate.
- `paired_comparison`: two policies run on the same draws (trial k of one seed is the same
  palm start, object turn, mass and friction for both). A draw is won by a policy when its
  grasp succeeds and the other's fails; draws both pass or both fail say nothing about which
  is better. The exact two-sided sign test on the won and lost draws (McNemar's exact test)
  gives the p-value of "neither is better".
"""

from dataclasses import asdict, dataclass

from scipy.stats import binomtest


def wilson_interval(successes: int, trials: int, confidence: float = 0.95):
    """(low, high) of the Wilson score interval of successes / trials."""
    if trials <= 0:
        return (0.0, 1.0)
    interval = binomtest(successes, trials).proportion_ci(confidence, method="wilson")
    return (float(interval.low), float(interval.high))


def sign_test(won: int, lost: int) -> float:
    """The exact two-sided sign test's p-value of won against lost (1 when there are none)."""
    return float(binomtest(won, won + lost, 0.5).pvalue) if won + lost else 1.0


@dataclass
class PairedComparison:
    first: str
    second: str
    key: str  # "lift" or "shake": which success is compared
    trials: int  # draws both were run on
    won: int  # draws where `first` succeeded and `second` failed
    lost: int  # draws where `second` succeeded and `first` failed
    p_value: float  # exact two-sided sign test on won against lost (1 when there are none)

    def as_dict(self):
        return asdict(self)


def paired_comparison(first, second, key="shake", first_name="first",
                      second_name="second") -> PairedComparison:
    """Compares two lists of per-trial records of the same draws (the eval JSON's
    `per_trial`), matched by their `trial` number, on `<key>_success`."""
    theirs = {r["trial"]: bool(r[f"{key}_success"]) for r in second}
    won = lost = trials = 0
    for record in first:
        if record["trial"] not in theirs:
            continue
        ours, other = bool(record[f"{key}_success"]), theirs[record["trial"]]
        trials += 1
        won += ours and not other
        lost += other and not ours
    return PairedComparison(first=first_name, second=second_name, key=key, trials=trials,
                            won=won, lost=lost, p_value=sign_test(won, lost))


def pooled(comparisons, first_name="first", second_name="second") -> PairedComparison:
    """The won and lost draws of several comparisons (objects, conditions) taken together."""
    comparisons = list(comparisons)
    won = sum(c.won for c in comparisons)
    lost = sum(c.lost for c in comparisons)
    return PairedComparison(first=first_name, second=second_name,
                            key=comparisons[0].key if comparisons else "shake",
                            trials=sum(c.trials for c in comparisons), won=won, lost=lost,
                            p_value=sign_test(won, lost))
