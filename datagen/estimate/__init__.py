"""The estimate stage: a monocular pose estimator on rendered frames, its landmarks fitted
to smpl24 rotations, and the noisy stream paired with the clean ground truth in shards."""
