"""The product: any estimator's output read into smpl24 (:mod:`~trainer.refine.motion_input`,
:mod:`~trainer.refine.smpl_layout`), refined in overlapping windows faster than real time
(:mod:`~trainer.refine.refiner`) and written as shards, BVH or USD
(:mod:`~trainer.refine.motion_export`, :mod:`~trainer.refine.usd_skel`), behind ``trainer refine``."""
