"""Evaluation: a trained refiner against the raw stream, the classic filters
(:mod:`~trainer.evaluate.filters`) and a SmoothNet-style MLP (:mod:`~trainer.evaluate.smoothnet`)
on one split (:mod:`~trainer.evaluate.evaluation`), the HTML report and its plots
(:mod:`~trainer.evaluate.report`), the headline (:mod:`~trainer.evaluate.headline`) and the
loss-term ablation (:mod:`~trainer.evaluate.ablate`), behind ``trainer eval|headline|ablate``."""
