"""Training: shards to windows (:mod:`~trainer.train.dataset`: yaw canonicalisation, mirror
augmentation), the subject/performer split (:mod:`~trainer.train.split`), the five-term loss
(:mod:`~trainer.train.losses`) and the loop that fits, validates and checkpoints a refiner
(:mod:`~trainer.train.fit`), behind ``trainer fit`` (:mod:`~trainer.train.cli`)."""
