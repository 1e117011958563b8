"""The estimate stage: a monocular pose estimator on rendered frames (MediaPipe BlazePose,
:mod:`~datagen.estimate.mediapipe_pose`, the only module that imports mediapipe), its
landmarks put in a gravity-aligned ground frame and fitted to smpl24 rotations
(:mod:`~datagen.estimate.ground_frame`, :mod:`~datagen.estimate.landmark_fit`), and the noisy
stream paired with the clean ground truth in shards (:mod:`~datagen.estimate.rendered_pair`,
:mod:`~datagen.estimate.estimate_run`); a video or frame folder becomes a noisy-only stream
(:mod:`~datagen.estimate.video_stream`). Behind ``datagen estimate``.
"""
