"""Where one training epoch of the pose module spends its time: torch's profiler over one epoch, one thread.

The first 300 episodes of the committed ``agent_aware-close`` dataset, split and balanced as ``aae train`` does
(228 training samples, batches of 10); the encoder's structure is computed first (as ``WithStructure`` does on the
first epoch), an untimed epoch warms up, then one epoch runs under the profiler and its operators print by self time.

    python docs/experiments/2026-12-24-training-speed/profile_epoch.py [EPISODES]
"""

import sys
import time

import torch
from torch.profiler import ProfilerActivity, profile

from baselines.affordance.config import TrainConfig
from baselines.affordance.dataset import PoseDataset, WithStructure, split_objects
from baselines.affordance.network import AffordanceNetwork
from baselines.affordance.train import POSE_MODULE, _epoch

torch.set_num_threads(1)
config = TrainConfig(data_episodes=int(sys.argv[1]) if len(sys.argv) > 1 else 300)
torch.manual_seed(config.seed)
everything = PoseDataset(["baselines/affordance/datasets/agent_aware-close"], config.points, balance=None,
                         seed=config.seed, episodes=config.data_episodes)
training_objects, _ = split_objects(everything.objects, config.validation, config.seed)
network = AffordanceNetwork()
training = WithStructure(everything.subset(training_objects, "dropping", config.seed), network.encoder)
start = time.perf_counter()
for index in range(len(training)):
    training[index]
print(f"structure of {len(training)} samples: {time.perf_counter() - start:.1f} s")
loader = torch.utils.data.DataLoader(training, batch_size=config.batch_size, shuffle=True,
                                     generator=torch.Generator().manual_seed(config.seed))
optimizer = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
generator = torch.Generator().manual_seed(config.seed)
network.train()
start = time.perf_counter()
_epoch(POSE_MODULE, network, loader, optimizer, generator)
print(f"one epoch, unprofiled: {time.perf_counter() - start:.1f} s")
with profile(activities=[ProfilerActivity.CPU]) as profiler:
    _epoch(POSE_MODULE, network, loader, optimizer, generator)
print(profiler.key_averages().table(sort_by="self_cpu_time_total", row_limit=20))
