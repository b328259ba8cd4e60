"""The pose module's run settings: data collection (:class:`CollectConfig`) and training (:class:`TrainConfig`).

Plain dataclasses with no simulator or torch import, so the command line can read their defaults.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass

from agent_aware_envs.objects.physics import DEFAULT_JOINT_PHYSICS, preset
from agent_aware_envs.protocols import TASKS
from agent_aware_envs.robots import FLOATING_FINGER, MOBILE_PANDA_FINGER, ROBOT_UIDS


@dataclass(frozen=True)
class CollectConfig:
    """One collection run.

    Attributes:
        task: "open" or "close".
        robot: "mobile_panda_finger" (agent-aware data) or "floating_finger" (end-effector-aware data).
        episodes: how many episodes the run holds in all.
        categories: object categories, taken in turn (paper: trained on ovens and dishwashers).
        seed: env seed of episode 0.
        shard_size: episodes per shard file.
        reach_s, interact_s: the paper's limits on reaching and interacting (s).
        max_points: object points kept per cloud (uniformly drawn from the camera's returns on the object).
        precheck: the full robot's feasibility check of a drawn pose before the controller runs (a key of
            :data:`PRECHECKS`); a pose that fails it is labelled a failure without running the controller, as the
            paper authors' collection does. The floating finger starts at the pose: nothing is checked.
        reward: what labels a tried pose a success (a key of :data:`REWARDS`).
        interaction: what an episode tries at the drawn contact (a key of :data:`INTERACTIONS`).
        camera_backend: the robot camera's backend (the env's ``camera_backend``). Ray casting (the default) needs
            no render device, so the clouds can be regenerated from the seeds on any machine.
        joint_physics: the object joint's physics preset (the env's ``joint_physics``; default: the envs' default).
            A dataset that does not name one was collected under ``calibrated-balanced`` (:data:`BEFORE_SETTINGS`).
    """

    task: str = "open"
    robot: str = MOBILE_PANDA_FINGER
    episodes: int = 100
    categories: tuple[str, ...] = ("oven", "dishwasher")
    seed: int = 0
    shard_size: int = 50
    reach_s: float = 30.0
    interact_s: float = 5.0
    max_points: int = 6000
    precheck: str = "ik"
    reward: str = "interaction"
    interaction: str = "pose"
    camera_backend: str = "raycast"
    joint_physics: str = DEFAULT_JOINT_PHYSICS

    def __post_init__(self):
        preset(self.joint_physics)  # a bad name fails here, naming the valid ones
        if self.task not in TASKS:
            raise ValueError(f"task must be one of {TASKS}, got {self.task!r}")
        if self.robot not in ROBOT_UIDS:
            raise ValueError(f"robot must be one of {ROBOT_UIDS}, got {self.robot!r}")
        if self.precheck not in PRECHECKS:
            raise ValueError(f"precheck must be one of {sorted(PRECHECKS)}, got {self.precheck!r}")
        if self.reward not in REWARDS:
            raise ValueError(f"reward must be one of {sorted(REWARDS)}, got {self.reward!r}")
        if self.interaction not in INTERACTIONS:
            raise ValueError(f"interaction must be one of {sorted(INTERACTIONS)}, got {self.interaction!r}")
        if self.interaction == "trajectory" and self.robot != FLOATING_FINGER:
            raise ValueError("trajectory episodes move the floating finger (robot='floating_finger'), as VAT-Mart's "
                             f"data moves a bare gripper; got robot={self.robot!r}")
        if self.episodes < 1 or self.shard_size < 1:
            raise ValueError(f"episodes and shard_size must be positive, got {self.episodes}, {self.shard_size}")


BEFORE_SETTINGS = {"joint_physics": "calibrated-balanced"}
"""What a dataset whose ``config.json`` lacks a setting was collected with, where that is not the setting's default."""


def settings_as_collected(found: dict) -> dict:
    """A dataset's ``config.json`` settings, each one it lacks (added since it was collected) at what such runs did."""
    return {**json.loads(json.dumps(asdict(CollectConfig()))), **BEFORE_SETTINGS, **found}


PRECHECKS = {
    "none": "every drawn pose is tried by the controller",
    "ik": "a pose the robot's whole-body IK does not reach (policies.ik.solve_pose_ik) is a failure",
    "ik_collision": "as ik, and a pose whose IK solution puts the robot, at rest, in contact with the object or "
                    "itself (the finger left out) is a failure",
}
"""The collection's feasibility checks (:attr:`CollectConfig.precheck`)."""


INTERACTIONS = {
    "pose": "the paper's: the robot reaches the drawn pose and interacts through the controller (sample protocol)",
    "trajectory": "VAT-Mart's: the floating finger starts at the drawn pose and follows a sampled trajectory of "
                  "waypoints open loop (vatmart protocol); the record keeps the trajectory and the motion it achieved",
}
"""What a collection episode tries (:attr:`CollectConfig.interaction`)."""


REWARDS = {
    "interaction": "the interaction (from the moment the pose was reached) moved the part 5 deg toward the target "
                   "(the paper's label)",
    "sample_success": "the env's sample-protocol success: the part moved 5 deg toward the target over the episode, "
                      "the reach included (what a sample success counts at test time)",
}
"""The collection's labels (:attr:`CollectConfig.reward`)."""


BALANCING = {
    "dropping": "the larger class drawn down (seeded) to the smaller's count (the shipped checkpoints' rule)",
    "repeating": "the smaller class repeated up to the larger's count, so no episode is left out",
}
"""How a training set is made to hold as many successes as failures (paper: "we balance the dataset")."""


@dataclass
class TrainConfig:
    """Training settings (defaults: the paper's).

    Attributes:
        learning_rate, batch_size: Adam's rate and the batch size.
        plateau_patience, plateau_factor, plateau_threshold, min_learning_rate: the learning-rate schedule
            (ReduceLROnPlateau on the validation loss, relative threshold).
        stop_patience, stop_threshold: early stopping (epochs without a relative improvement of this much).
        max_epochs: a hard cap.
        validation: share of the objects held out.
        points: cloud size per sample.
        balance: equal successes and failures in the training set (the paper); off only for tests on a handful
            of episodes.
        balance_by: how (a key of :data:`BALANCING`): dropping the larger class, as
            the shipped checkpoints were trained, or repeating the smaller one, which keeps every episode.
        validation_loss: how the held-out episodes weigh in the affordance term of the validation loss, which the
            schedule and early stopping follow (a key of :data:`VALIDATION_LOSSES`).
        seed: for the split, the balancing, the sampling and the initial weights.
        data_episodes: train on the first this many episodes of each dataset; 0 takes every finished shard.
        max_training_samples: at most this many training samples after balancing, half of each class (a seeded draw);
            0 keeps them all. The paper's balanced set held about 3 300 (12 000 episodes, 13.6% successes).
        label: what a pose-module sample's label is (a key of :data:`LABELS`): the reward its collection recorded,
            or Table I's sample success, read from the record's reach flag and sample success.
    """

    learning_rate: float = 1e-4
    batch_size: int = 10
    plateau_patience: int = 5
    plateau_factor: float = 0.2
    plateau_threshold: float = 0.02
    min_learning_rate: float = 1e-6
    stop_patience: int = 12
    stop_threshold: float = 0.05
    max_epochs: int = 200
    validation: float = 0.1
    points: int = 4096
    balance: bool = True
    balance_by: str = "dropping"
    validation_loss: str = "balanced"
    seed: int = 0
    data_episodes: int = 0
    max_training_samples: int = 0
    label: str = "reward"

    def __post_init__(self):
        if self.balance_by not in BALANCING:
            raise ValueError(f"balance_by is one of {sorted(BALANCING)}, not {self.balance_by!r}")
        if self.validation_loss not in VALIDATION_LOSSES:
            raise ValueError(f"validation_loss is one of {sorted(VALIDATION_LOSSES)}, not {self.validation_loss!r}")
        if self.label not in LABELS:
            raise ValueError(f"label is one of {sorted(LABELS)}, not {self.label!r}")
        if self.max_training_samples < 0 or self.max_training_samples == 1:
            raise ValueError(f"max_training_samples is 0 (no cap) or at least 2, not {self.max_training_samples}")


LABELS = {
    "reward": "the reward the collection recorded (its --reward: the interaction's 5 deg, or the env's sample success)",
    "reached_success": "Table I's sample success: the pose was reached and the part moved 5 deg toward the target "
                       "(a push during the reach of a pose never reached is no success)",
}
"""The labels of :attr:`TrainConfig.label`; both are read from the records, so a dataset is not collected again."""


VALIDATION_LOSSES = {
    "balanced": "successes and failures count half each, the paper's loss (it balances its whole dataset) over "
                "every held-out episode: a network trained on half successes may shift all its predictions where a "
                "quarter of the held-out poses succeed, and that shift, which leaves their ranking as it is, then "
                "barely moves the loss",
    "natural": "each held-out episode counts once, as runs did before this setting",
}
"""The weightings of :attr:`TrainConfig.validation_loss`; the ROC-AUC is the same under either."""


MODEL_KINDS = {"pose_module": "baselines.affordance.train:POSE_MODULE", "vatmart": "baselines.vatmart.train:VATMART"}
"""Every training kind (``aae train --model``) by name, as ``module:attribute``; imported when asked for
(:func:`baselines.affordance.train.model_kind`), since each kind builds on the training module."""
