"""The render job farm: a job file (:mod:`~datagen.farm.job`, frozen and validated from TOML)
expanded into deterministic tasks (:mod:`~datagen.farm.tasks`, :mod:`~datagen.farm.sources`),
and the scheduler (:mod:`~datagen.farm.executor`: retries, timeouts, resume) that hands them to
a pool of render workers on this machine (:mod:`~datagen.farm.local_executor`) or on a Ray
cluster (:mod:`~datagen.farm.ray_executor`, the only module that imports ray). Behind
``datagen render``.
"""
