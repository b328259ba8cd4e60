"""The PointNet++ pose module: sampling and grouping, shapes, and losses that fall on a fixed batch."""

from __future__ import annotations

import pytest
import torch

from baselines.affordance.network import (
    AffordanceConfig,
    AffordanceNetwork,
    Batch,
    losses,
    normalize_cloud,
    point_context,
)
from baselines.affordance.pointnet2 import PointNet2, PointNet2Config, ball_query, farthest_point_sample

TINY = PointNet2Config(centroids=(64, 16), radii=(0.2, 0.5), neighbours=(16, 8), sa_channels=((16, 32), (32, 64)),
                       fp_channels=((64,), (32, 32)))


def test_farthest_point_sampling_spreads_and_ball_query_stays_within_the_radius():
    generator = torch.Generator().manual_seed(0)
    xyz = torch.rand(2, 500, 3, generator=generator)
    index = farthest_point_sample(xyz, 40)
    assert index.shape == (2, 40) and all(len(set(row.tolist())) == 40 for row in index)
    chosen = torch.gather(xyz, 1, index[..., None].expand(-1, -1, 3))
    # every point lies closer to the chosen set than the chosen points lie to each other (the FPS property)
    spread = torch.cdist(chosen, chosen) + torch.eye(40) * 9
    assert bool((torch.cdist(xyz, chosen).amin(-1).amax(-1) <= spread.amin(-1).amin(-1) + 1e-6).all())
    group = ball_query(xyz, chosen, 0.15, 8)
    assert group.shape == (2, 40, 8)
    neighbours = torch.gather(xyz, 1, group.reshape(2, -1, 1).expand(-1, -1, 3)).reshape(2, 40, 8, 3)
    assert bool(((neighbours - chosen[:, :, None]).norm(dim=-1) <= 0.15 + 1e-6).all())


def test_encoder_gives_a_feature_per_point_and_the_default_sizes_are_where2acts():
    encoder = PointNet2(TINY)
    xyz, _, scale = normalize_cloud(torch.rand(3, 300, 3) * 2.0 + 5.0)
    assert float(xyz.norm(dim=-1).max()) == pytest.approx(1.0) and scale.shape == (3,)
    assert encoder(xyz).shape == (3, 300, 32)
    default = PointNet2()
    assert default.feature_size == 128 and default.config.centroids == (1024, 256, 64, 16)


def test_features_at_query_points_and_from_a_kept_structure_equal_the_full_pass():
    torch.manual_seed(0)
    encoder = PointNet2(TINY)
    xyz, _, _ = normalize_cloud(torch.rand(2, 300, 3))
    at = torch.tensor([[0, 7, 299], [5, 5, 1]])
    full = encoder(xyz)
    assert torch.allclose(encoder(xyz, at=at), full[torch.arange(2)[:, None], at], atol=1e-5)
    kept = encoder.structure(xyz, at)
    assert kept["groups0"].shape == (2, 64, 16) and kept["nearest1"].shape == (2, 3, 3)
    assert torch.equal(encoder(xyz, kept, at), encoder(xyz, at=at))
    everywhere = torch.cat([torch.arange(300).flip(0), torch.tensor([4, 4])])[None].expand(2, -1)  # more than N
    assert torch.allclose(encoder(xyz, at=everywhere), full[torch.arange(2)[:, None], everywhere], atol=1e-5)


def test_the_propagation_computes_only_where_a_query_point_reads():
    torch.manual_seed(0)
    encoder = PointNet2()
    xyz, _, _ = normalize_cloud(torch.rand(1, 4096, 3))
    at = torch.tensor([[17]])
    kept = encoder.structure(xyz, at)
    assert [kept[f"rows{level}"].shape[1] for level in range(4)] == [27, 9, 3, 1]  # instead of 64, 256, 1024, 4096
    with torch.no_grad():
        assert torch.allclose(encoder(xyz, kept, at), encoder(xyz)[:, 17:18], atol=1e-5)
    wide = encoder.structure(xyz, torch.arange(40)[None])  # 3 x 120 rows would outnumber the 256 second-level points
    assert [wide[f"rows{level}"].shape[1] for level in range(4)] == [64, 256, 120, 40]


def test_a_kept_structure_serves_every_epoch_of_a_training_set():
    from baselines.affordance.dataset import WithStructure, to_batch

    encoder = PointNet2(TINY)
    clouds, _, _ = normalize_cloud(torch.rand(4, 200, 3))
    samples = [dict(xyz=clouds[i], quaternion=torch.tensor([1.0, 0, 0, 0]), task=torch.tensor(0.5),
                    reward=torch.tensor(float(i % 2))) for i in range(4)]
    kept = WithStructure(samples, encoder)
    batch = to_batch(torch.utils.data.default_collate([kept[i] for i in range(4)]))
    assert batch.structure["groups0"].dtype == torch.int32 and batch.structure["nearest1"].shape == (4, 1, 3)
    assert kept[2] is kept[2]  # computed once
    assert torch.equal(encoder(batch.xyz, batch.structure, batch.point[:, None]),
                       encoder(clouds, at=torch.zeros(4, 1, dtype=torch.long)))


def _fixed_batch(count: int = 6, points: int = 256) -> Batch:
    generator = torch.Generator().manual_seed(1)
    xyz, _, _ = normalize_cloud(torch.rand(count, points, 3, generator=generator))
    quaternion = torch.nn.functional.normalize(torch.randn(count, 4, generator=generator), dim=-1)
    return Batch(xyz=xyz, point=torch.randint(points, (count,), generator=generator), quaternion=quaternion,
                 task=torch.rand(count, generator=generator) * 2 - 1, reward=torch.tensor([1.0, 0.0] * (count // 2)))


def test_losses_fall_on_a_fixed_small_batch():
    torch.manual_seed(0)
    network = AffordanceNetwork(AffordanceConfig(encoder=TINY, hidden=32, proposals=4))
    batch = _fixed_batch()
    optimizer = torch.optim.Adam(network.parameters(), lr=3e-3)
    first = None
    for step in range(150):
        terms, _ = losses(network, batch, torch.Generator().manual_seed(step))
        first = first or {k: float(v.detach()) for k, v in terms.items()}
        optimizer.zero_grad()
        terms["total"].backward()
        optimizer.step()
    last = {k: float(v.detach()) for k, v in losses(network, batch, torch.Generator().manual_seed(0))[0].items()}
    assert last["affordance"] < 0.5 * first["affordance"]
    assert last["orientation"] < 0.5 * first["orientation"]
    assert last["total"] < 0.5 * first["total"]


def test_heads_take_contexts_of_any_batch_shape():
    network = AffordanceNetwork(AffordanceConfig(encoder=TINY, hidden=16))
    batch = _fixed_batch(2, 128)
    context = point_context(network, batch.xyz, torch.tensor([[0, 5, 9], [1, 2, 3]]), batch.task)
    assert context.shape == (2, 3, 32 + 4)
    quaternion = network.propose_orientations(context, torch.randn(2, 3, 10))
    assert torch.allclose(quaternion.norm(dim=-1), torch.ones(2, 3), atol=1e-6)
    assert network.affordance_logit(context, quaternion).shape == (2, 3)
    assert bool(((network.actionability_score(context) >= 0) & (network.actionability_score(context) <= 1)).all())


def test_the_fed_points_are_a_uniform_draw_that_always_holds_the_movable_part():
    import numpy as np

    from baselines.affordance.inference import fed_points

    mask = np.zeros(50_000, dtype=bool)
    mask[::10] = True  # a part the draw sees anyway: the plain uniform draw, unchanged
    assert np.array_equal(fed_points(mask, 4096, np.random.default_rng(3)),
                          np.random.default_rng(3).choice(50_000, size=4096, replace=False))
    sliver = np.zeros(50_000, dtype=bool)
    sliver[[7, 49_999]] = True  # two points that 4096 draws of 50 000 miss (for this seed)
    assert not sliver[np.random.default_rng(3).choice(50_000, size=4096, replace=False)].any()
    fed = fed_points(sliver, 4096, np.random.default_rng(3))
    assert len(fed) == 4096 and set(np.flatnonzero(sliver)) <= set(fed.tolist())
    small = np.ones(100, dtype=bool)  # fewer points than fed: drawn with replacement
    assert len(fed_points(small, 4096, np.random.default_rng(0))) == 4096
