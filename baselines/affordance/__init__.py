"""The pose module: data collection, dataset, network, training, inference, release and metrics.

* :mod:`~baselines.affordance.config`: the collection and training settings;
* :mod:`~baselines.affordance.collect`: resumable data collection with the random agent;
* :mod:`~baselines.affordance.dataset`: collected episodes as training samples;
* :mod:`~baselines.affordance.pointnet2`, :mod:`~baselines.affordance.network`: the PointNet++ encoder and
  the actionability, orientation-proposal and affordance heads;
* :mod:`~baselines.affordance.train`, :mod:`~baselines.affordance.metrics`: training and its metrics;
* :mod:`~baselines.affordance.inference`: the trained network at test time and the agents that use it;
* :mod:`~baselines.affordance.release`: shipping a run's best epoch with its model card.
"""
