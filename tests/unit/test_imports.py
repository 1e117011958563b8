"""The roles stay separable: the trainer and datagen's numpy core never load Blender,
MediaPipe or Ray, and the trainer works with the datagen extra not installed at all."""

import subprocess
import sys

import pytest

from tests.fixtures import REPO_ROOT

HEAVY = ("bpy", "mediapipe", "ray")
DATAGEN_EXTRA = ("bpy", "mediapipe", "ray", "OpenImageIO", "OpenEXR", "cv2", "jax", "anny", "warp")
LIGHT_MODULES = (
    "datagen", "datagen.skeleton", "datagen.rotations", "datagen.kinematics", "datagen.mirror",
    "datagen.yaw", "datagen.shards", "datagen.cli", "datagen.shards.report", "datagen.estimate.landmark_fit",
    "datagen.simulate.noise_model", "datagen.render.rendered_task", "trainer", "trainer.cli", "trainer.train.fit",
    "trainer.train.dataset", "trainer.model", "trainer.train.losses",
)  # fmt: skip


def run_python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO_ROOT, timeout=120)


def test_light_modules_load_neither_bpy_mediapipe_nor_ray():
    code = (
        "import importlib, sys\n"
        f"for m in {LIGHT_MODULES!r}: importlib.import_module(m)\n"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    result = run_python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "", f"loaded: {result.stdout.strip()}"


def test_trainer_imports_and_reads_shards_with_the_datagen_extra_absent(tmp_path):
    # A finder that makes every datagen-extra package unimportable, as on a GPU node
    # where only `mocap-refinery[train]` is installed.
    code = f"""
import importlib.abc, sys
BLOCKED = {DATAGEN_EXTRA!r}
class Absent(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked by the test)")
sys.meta_path.insert(0, Absent())
import trainer, trainer.cli
from datagen.shards import read_shard, write_shard
from datagen.shards.example import example_clip
path = write_shard({str(tmp_path / "x.h5")!r}, [example_clip(0, 30)], fps=30.0)
header, clips = read_shard(path)
assert len(clips) == 1 and header.skeleton == 'smpl24'
# And it trains: a few steps of the tiny refiner.
from trainer.config import PRESETS
from trainer.train.fit import fit
many = write_shard({str(tmp_path / "many.h5")!r}, [example_clip(i, 40) for i in range(4)], fps=30.0)
assert fit([many], {str(tmp_path / "run")!r}, PRESETS['tiny'], max_steps=2)['steps'] == 2
print(sorted(m for m in BLOCKED if m in sys.modules))
"""
    result = run_python(code)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


@pytest.mark.slow
def test_console_scripts_and_module_entry_points_run():
    bindir = __import__("pathlib").Path(sys.executable).parent
    for argv in (
        [str(bindir / "datagen"), "--version"],
        [str(bindir / "trainer"), "--version"],
        [sys.executable, "-m", "datagen", "--help"],
        [sys.executable, "-m", "trainer", "--help"],
    ):
        result = subprocess.run(argv, capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, (argv, result.stderr)
        assert "datagen" in result.stdout or "trainer" in result.stdout
