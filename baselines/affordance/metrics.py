"""Metrics of the pose module: ROC-AUC, and how far collected rewards are a property of the pose."""

from __future__ import annotations

import math

import numpy as np
import torch


def roc_auc(scores, labels) -> float:
    """Area under the ROC curve of ``scores`` (M,) for binary ``labels`` (M,) (ties count half); nan with one class."""
    scores, labels = torch.as_tensor(scores, dtype=torch.float64), torch.as_tensor(labels).bool()
    positive, negative = scores[labels], scores[~labels]
    if len(positive) == 0 or len(negative) == 0:
        return math.nan
    above = (positive[:, None] > negative[None]).double() + 0.5 * (positive[:, None] == negative[None]).double()
    return float(above.mean())


def label_repeatability(rewards: np.ndarray, bootstrap: int = 1000, seed: int = 0) -> dict[str, float]:
    """How far one pose's reward is a property of the pose, from each pose run twice under other controller noise.

    Args:
        rewards: (N, 2) 0/1, the rewards of N episodes' poses in two runs each.
        bootstrap: number of bootstrap resamples of the N pairs behind the ceiling's 5-95% interval.
        seed: seed of the bootstrap's resampling.

    Returns:
        ``rate`` (success fraction), ``split`` (fraction of poses whose two runs disagree), ``run_as_score_auc``
        (ROC-AUC of run 1's reward as a score for run 2's) and ``ceiling_auc`` with its bootstrap 5-95%
        interval ``ceiling_low``, ``ceiling_high``: the highest ROC-AUC against one run's reward that scoring each
        pose by its true success probability p can reach, over every law of p with the mean and variance the
        pairs give (E[p^2] is the fraction of poses that succeed in both runs; :func:`_ceiling_auc`). No
        predictor, trained on any amount of such data, scores above the ceiling in expectation.
    """
    rewards = np.asarray(rewards, dtype=float)
    if rewards.ndim != 2 or rewards.shape[1] != 2:
        raise ValueError(f"rewards must be (N, 2), got {rewards.shape}")
    first, second = rewards[:, 0] > 0.5, rewards[:, 1] > 0.5
    run_as_score = roc_auc(rewards[:, 0], second)
    rng = np.random.default_rng(seed)
    draws = [_ceiling_auc(rewards[rng.integers(0, len(rewards), len(rewards))]) for _ in range(bootstrap)]
    return dict(rate=float(rewards.mean()), split=float((first != second).mean()), run_as_score_auc=run_as_score,
                ceiling_auc=_ceiling_auc(rewards), ceiling_low=float(np.percentile(draws, 5)),
                ceiling_high=float(np.percentile(draws, 95)))


def _ceiling_auc(rewards: np.ndarray) -> float:
    """The largest ROC-AUC of scoring by p against one Bernoulli(p) label, over every law of p with given moments.

    The moments are the pairs' mean m and variance v; the AUC is 1/2 + sqrt(v / 12) / (m (1 - m)), capped at 1.

    Why: for two poses' p and q drawn from the law, AUC m (1 - m) = E[p (1 - q) ([p > q] + [p = q] / 2)]
    = E[p U] - m^2 / 2, U the probability transform of p (ties split at random), uniform on [0, 1]. So
    AUC m (1 - m) = m (1 - m) / 2 + Cov(p, U), and Cauchy-Schwarz bounds the covariance by sqrt(v / 12). A
    uniform p attains it where one with that mean and variance fits in [0, 1]: there no bound from the two
    moments alone is lower.
    """
    mean, both = rewards.mean(), (rewards.sum(1) == 2).mean()
    variance = both - mean**2
    if mean in (0.0, 1.0) or variance <= 0:
        return 0.5  # no pose-to-pose difference in p is visible: nothing ranks better than chance
    return float(min(1.0, 0.5 + np.sqrt(variance / 12) / (mean * (1 - mean))))


def label_statistics(pairs: list[dict], refused: set[str], reward: str = "interaction", label: str = "reward") -> dict:
    """How far the bench's ``pairs`` agree, a pose whose refusal is in ``refused`` labelled a failure in both runs.

    That is the labelling of a collection with that check and that ``reward`` (a key of
    :data:`~baselines.affordance.config.REWARDS`), read as training's ``label`` reads it (a key of
    :data:`~baselines.affordance.config.LABELS`: the reward, or the pose reached and the sample success). Returns
    :func:`label_repeatability`'s figures plus where the runs part (``reach_split``,
    ``reached_both``, ``split_reached_both``) and the share refused (``refused``).
    """
    kept = np.array([pair["precheck"] not in refused for pair in pairs])
    reached = np.array([pair["reached"] for pair in pairs]) & kept[:, None]
    if label == "reached_success":
        rewards = np.array([pair["sample_success"] for pair in pairs], dtype=int) * reached
    else:
        rewards = np.array([pair["reward" if reward == "interaction" else "sample_success"] for pair in pairs],
                           dtype=int) * kept[:, None]
    result = label_repeatability(rewards)
    both = reached.all(axis=1)
    result.update(reach_split=float((reached[:, 0] != reached[:, 1]).mean()), reached_both=float(both.mean()),
                  split_reached_both=float((rewards[both, 0] != rewards[both, 1]).mean()) if both.any() else math.nan,
                  refused=float(1 - kept.mean()))
    return result


PRECHECK_REFUSALS = {"none": set(), "ik": {"ik", "footprint"}, "ik_collision": {"ik", "footprint", "contact"}}
"""The refusals (:func:`baselines.feasibility.pose_refusal`) under which each collection check labels a pose a
failure."""
