"""Render presets: engine, resolution, samples, denoising (pure data; the Blender adapter applies them).

A preset's ``resolution`` is the size one image is rendered at (a still, or a job with
one size). ``resolutions``, when given, are the sizes a job's clips draw from, one per
clip: the corpus-sized presets film 16:9, 4:3 and square frames like real footage, each
near the pixel count of their square ``resolution`` (demo: 256 x 256 = 65 536 pixels,
its mix 65 536 to 82 944; production: 512 x 512, its mix 262 144 to 331 776), so a
clip's render time stays about the same.
"""

from __future__ import annotations

from dataclasses import dataclass

ENGINES = ("CYCLES", "BLENDER_EEVEE", "BLENDER_WORKBENCH")
# OpenImageDenoise's quality (Cycles' denoising_quality; fast also prefilters its guides fast)
DENOISE_QUALITIES = ("high", "balanced", "fast")


@dataclass(frozen=True)
class RenderPreset:
    """How frames are rendered. ``resolution`` is (width, height) in pixels; ``resolutions``
    the (width, height) sizes a job's clips draw from (empty: every clip at ``resolution``)."""

    name: str
    engine: str = "CYCLES"
    resolution: tuple[int, int] = (256, 256)
    samples: int = 16
    denoise: bool = False
    threads: int = 0  # 0: all cores
    view_transform: str = "Standard"  # plain sRGB display, what the estimator reads back
    max_bounces: int = 4
    resolutions: tuple[tuple[int, int], ...] = ()
    denoise_quality: str = "high"

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise ValueError(f"render engine {self.engine!r}, allowed: {', '.join(ENGINES)}")
        for w, h in (self.resolution, *self.resolutions):
            if not (16 <= w <= 8192 and 16 <= h <= 8192):
                raise ValueError(f"resolution {(w, h)}, allowed: 16-8192 pixels per side")
        if not 1 <= self.samples <= 4096:
            raise ValueError(f"samples {self.samples}, allowed: 1-4096")
        if self.denoise_quality not in DENOISE_QUALITIES:
            raise ValueError(f"denoise quality {self.denoise_quality!r}, allowed: {', '.join(DENOISE_QUALITIES)}")


PRESETS: dict[str, RenderPreset] = {
    # tests and smoke runs: a few seconds a frame on 2 cores
    "tiny": RenderPreset("tiny", "CYCLES", (128, 128), samples=8),
    # the demo and MediaPipe's minimum for reliable detection; its clips 16:9, 4:3 or square
    "demo": RenderPreset(
        "demo", "CYCLES", (256, 256), samples=16, denoise=True, resolutions=((384, 216), (320, 240), (256, 256))
    ),
    "production": RenderPreset(
        "production",
        "CYCLES",
        (512, 512),
        samples=32,
        denoise=True,
        max_bounces=6,
        resolutions=((768, 432), (640, 480), (512, 512)),
    ),
    # the training corpus: the cheapest preset whose MediaPipe error statistics stayed within
    # 10% of production's on the same clips (benchmarks/render_presets.py: 0.08x its cost,
    # half of demo's); the demo's sizes, 8 samples, one light bounce, fast denoising
    "corpus": RenderPreset(
        "corpus",
        "CYCLES",
        (256, 256),
        samples=8,
        denoise=True,
        max_bounces=1,
        resolutions=((384, 216), (320, 240), (256, 256)),
        denoise_quality="fast",
    ),
    # eyeballing scenes fast: Workbench (material colours, studio light, no HDRI
    # lighting) through Mesa's software GL; EEVEE there costs ~60 s/frame in shader builds
    "preview": RenderPreset("preview", "BLENDER_WORKBENCH", (256, 256), samples=1),
}


def get_preset(name: str) -> RenderPreset:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown render preset {name!r}; presets: {', '.join(PRESETS)}") from None
