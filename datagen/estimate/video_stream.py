"""Footage a studio brings: a video file or a folder of frames -> a noisy-only stream shard.

Frames are decoded with OpenCV (mediapipe installs it) and go through the same estimator
and fit as renders. The camera is what the user says (``--fov`` or ``--focal-mm`` with
``--sensor-mm``; 65 degrees horizontal by default, a phone's main camera), level, at the
height the feet imply. The shard (``kind="stream"``) has no clean motion: it is what
``trainer refine`` takes.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

FRAME_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp")
DEFAULT_FOV_DEG = 65.0


def read_video_frames(source: str | Path, fps: float | None = None) -> tuple[list[np.ndarray], float]:
    """(frames as (H, W, 3) uint8 RGB, fps) of a video file or a folder of images (sorted by name).

    ``fps`` overrides the file's rate; a folder of images needs it or gets 30.
    """
    import cv2

    source = Path(source)
    if source.is_dir():
        paths = sorted(p for p in source.iterdir() if p.suffix.lower() in FRAME_SUFFIXES)
        if not paths:
            raise ValueError(f"{source}: no frames ({', '.join(FRAME_SUFFIXES)}) in this folder")
        frames = []
        for path in paths:
            image = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if image is None:
                raise ValueError(f"{path}: OpenCV cannot read this image")
            if frames and image.shape != frames[0].shape:
                raise ValueError(
                    f"{path}: {image.shape[1]}x{image.shape[0]}, the first frame is "
                    f"{frames[0].shape[1]}x{frames[0].shape[0]}"
                )
            frames.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
        return frames, float(fps or 30.0)
    if not source.is_file():
        raise FileNotFoundError(f"{source}: no such video file or frames folder")
    capture = cv2.VideoCapture(str(source))
    if not capture.isOpened():
        raise ValueError(f"{source}: OpenCV cannot open this video")
    rate = fps or capture.get(cv2.CAP_PROP_FPS) or 30.0
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
    capture.release()
    if not frames:
        raise ValueError(f"{source}: no frames could be decoded")
    return frames, float(rate)


def video_intrinsics(
    width: int, height: int, fov_deg: float | None = None, focal_mm: float | None = None, sensor_mm: float | None = None
) -> np.ndarray:
    """(3, 3) K: from the horizontal field of view, or focal length and sensor width (both mm)."""
    if (focal_mm is None) != (sensor_mm is None):
        raise ValueError("--focal-mm and --sensor-mm go together (the sensor's width, mm)")
    if focal_mm is not None and fov_deg is not None:
        raise ValueError("give --fov or --focal-mm with --sensor-mm, not both")
    if focal_mm is not None:
        if not (focal_mm > 0 and sensor_mm > 0):
            raise ValueError(f"--focal-mm {focal_mm} --sensor-mm {sensor_mm}: both must be positive")
        f = focal_mm / sensor_mm * width
    else:
        fov = DEFAULT_FOV_DEG if fov_deg is None else fov_deg
        if not 1.0 <= fov <= 170.0:
            raise ValueError(f"--fov {fov}: allowed 1 to 170 degrees (horizontal)")
        f = (width / 2) / math.tan(math.radians(fov) / 2)
    return np.array([[f, 0.0, width / 2], [0.0, f, height / 2], [0.0, 0.0, 1.0]])


def stream_clip_id(source: Path) -> str:
    """A shard clip id from a file or folder name."""
    name = re.sub(r"[^A-Za-z0-9_.:+-]", "_", source.stem or source.name)
    return ("video_" + name if not re.match(r"[A-Za-z0-9_]", name) else name)[:128]


def estimate_video(
    source: str | Path,
    out: str | Path,
    estimator,
    fov_deg=None,
    focal_mm=None,
    sensor_mm=None,
    fps: float | None = None,
) -> dict:
    """Write the stream shard of ``source`` to ``out``; returns a summary."""
    import time

    from datagen.estimate.rendered_pair import fit_track
    from datagen.shards.schema import Camera, Clip, Motion
    from datagen.shards.writer import ShardWriter
    from datagen.skeleton import canonical_rest_offsets

    source = Path(source)
    video_intrinsics(2, 2, fov_deg, focal_mm, sensor_mm)  # bad lens arguments fail before decoding
    if fps is not None and not 0 < fps <= 1000:
        raise ValueError(f"--fps {fps}: allowed above 0, up to 1000")
    frames, rate = read_video_frames(source, fps)
    h, w = frames[0].shape[:2]
    K = video_intrinsics(w, h, fov_deg, focal_mm, sensor_mm)
    start = time.perf_counter()
    track = estimator.track(frames, K)
    estimate_s = time.perf_counter() - start
    start = time.perf_counter()
    fit, filled, ground_from_camera = fit_track(track, K, "level")
    fit_s = time.perf_counter() - start
    canonical = canonical_rest_offsets().astype(np.float32)
    camera_from_ground = np.tile(np.linalg.inv(ground_from_camera), (len(frames), 1, 1))
    clip = Clip(
        clip_id=stream_clip_id(source),
        subject_id=f"video:{stream_clip_id(source)}",
        performer_id="unknown:video",
        category="unknown",
        motion_source="video",
        seed=0,
        estimator_name=estimator.name,
        estimator_version=estimator.version,
        gravity_mode="level",
        hdri_id="none",
        rest_offsets=canonical,
        canonical_offsets=canonical,
        noisy=Motion(fit.rotations_quat_wxyz.astype(np.float32), fit.root_translation.astype(np.float32)),
        noisy_confidence=fit.confidence.astype(np.float32),
        camera=Camera(K, camera_from_ground, w, h),
        landmarks=filled.as_array(),
    )
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with ShardWriter(
        out,
        fps=rate,
        kind="stream",
        job={
            "estimate": {
                "video": str(source.resolve()),
                "estimator": estimator.name,
                "intrinsics": K.tolist(),
                "gravity": "level",
            }
        },
    ) as writer:
        writer.add_clip(clip)
    return {
        "video": str(source),
        "out": str(out),
        "frames": len(frames),
        "fps": rate,
        "detected_frames": int(track.detected.sum()),
        "focal_px": float(K[0, 0]),
        "camera_height_m": float(ground_from_camera[2, 3]),
        "estimator_frames_per_s": len(frames) / estimate_s,
        "fit_frames_per_s": len(frames) / max(fit_s, 1e-9),
    }
