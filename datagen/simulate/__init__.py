"""The simulate stage: the real estimator's error measured on rendered pairs (calibrate, a
:class:`~datagen.simulate.noise_model.NoiseModel` saved as JSON) and drawn onto clean library
motion (simulate), for paired shards at a fraction of a render's cost."""
