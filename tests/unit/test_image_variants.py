"""Image variants of a rendered clip: deterministic, JSON round trip, and geometry that follows the pixels.

The "render" is a small synthetic clip with a dot of a distinct colour drawn at each joint's
projected 2D: wherever a variant says a joint went, its dot must be there.
"""

import json

import numpy as np
import pytest

from datagen.estimate.image_variants import (
    CANONICAL_ORDER,
    VARIANT_KINDS,
    ImageVariant,
    VariantOp,
    apply_variant,
    sample_variant,
    video_encoder,
)
from datagen.skeleton import MIRROR_INDICES, NUM_JOINTS

cv2 = pytest.importorskip("cv2")
pytest.importorskip("av")

W, H, T, FPS = 160, 96, 10, 30.0
FOCAL = 120.0
K = np.array([[FOCAL, 0.0, W / 2], [0.0, FOCAL, H / 2], [0.0, 0.0, 1.0]])
# 26 well-separated colours (every {0, 128, 255}^3 but the background's neighbour black)
PALETTE = np.array([(r, g, b) for r in (0, 128, 255) for g in (0, 128, 255) for b in (0, 128, 255)][1:], np.uint8)
BACKGROUND = np.array([40, 40, 40], np.uint8)
DOT_RADIUS = 4


def project(k: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame points (OpenCV axes) -> (..., 2) pixels."""
    uvw = points @ k.T
    return uvw[..., :2] / uvw[..., 2:]


def joint_points(t: int = T) -> np.ndarray:
    """(T, 24, 3) camera-frame joints: a 8 x 3 grid of rays 20 x 28 px apart, drifting right 1 px a frame."""
    grid = np.stack(np.meshgrid(np.arange(8) * 20.0 + 10.0, np.arange(3) * 28.0 + 20.0), -1).reshape(-1, 2)
    depth = np.linspace(2.0, 5.0, NUM_JOINTS)
    uv = grid[None] + np.array([1.0, 0.0]) * np.arange(t)[:, None, None]
    xy = (uv - K[:2, 2]) / FOCAL * depth[None, :, None]
    return np.concatenate([xy, np.broadcast_to(depth[None, :, None], (t, NUM_JOINTS, 1))], -1)


def dot_clip(t: int = T):
    """(frames, joints_2d (T, 24, 2), visibility (T, 24), points (T, 24, 3)): a dot of PALETTE[j] at joint j."""
    points = joint_points(t)
    joints_2d = project(K, points)
    frames = []
    for i in range(t):
        frame = np.empty((H, W, 3), np.uint8)
        frame[:] = BACKGROUND
        for j, (u, v) in enumerate(joints_2d[i]):
            # continuous (u, v) is OpenCV pixel (u - 0.5, v - 0.5)
            cv2.circle(frame, (round(u - 0.5), round(v - 0.5)), DOT_RADIUS, PALETTE[j].tolist(), -1)
        frames.append(frame)
    return frames, joints_2d, np.ones((t, NUM_JOINTS)), points


def textured_clip(t: int = T, w: int = W, h: int = H, seed: int = 0) -> list[np.ndarray]:
    """A smooth random texture panning 2 px a frame (something codecs and blurs act on)."""
    rng = np.random.default_rng(seed)
    coarse = rng.integers(0, 256, (h // 6 + 1, (w + 2 * t) // 6 + 1, 3), dtype=np.uint8)
    big = cv2.resize(coarse, ((w + 2 * t), h), interpolation=cv2.INTER_CUBIC)
    return [np.ascontiguousarray(big[:, 2 * i : 2 * i + w]) for i in range(t)]


def colour_at(frame: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """The colour of the pixel holding continuous (u, v)."""
    return frame[int(np.floor(uv[1])), int(np.floor(uv[0]))]


def assert_dots_at(varied, joint_colours: np.ndarray) -> int:
    """Every visible joint's dot (colour joint_colours[j]) is under its varied 2D; returns the count checked."""
    checked = 0
    for i, frame in enumerate(varied.frames):
        for j in np.flatnonzero(varied.visibility[i] > 0):
            got = colour_at(frame, varied.joints_2d[i, j]).astype(int)
            assert np.abs(got - joint_colours[j]).max() <= 12, (i, j, got, joint_colours[j])
            checked += 1
    return checked


def one_op(kind: str, **params) -> ImageVariant:
    return ImageVariant(1, (VariantOp(kind, params),))


# --------------------------------------------------------------------------- sampling and records


@pytest.mark.parametrize("kind", VARIANT_KINDS)
def test_each_kind_is_deterministic_for_its_seed(kind):
    frames = textured_clip()
    _, joints_2d, visibility, _ = dot_clip()
    a = sample_variant(np.random.default_rng(7), 1, [kind], None, 1, (W, H), FPS, joints_2d=joints_2d)
    b = sample_variant(np.random.default_rng(7), 1, [kind], None, 1, (W, H), FPS, joints_2d=joints_2d)
    assert a == b and a.kinds == (kind,)
    c = ImageVariant.from_dict(json.loads(json.dumps(a.to_dict())))
    runs = [apply_variant(v, frames, K, joints_2d, visibility, FPS) for v in (a, b, c)]
    for run in runs[1:]:
        assert len(run.frames) == len(runs[0].frames)
        for x, y in zip(runs[0].frames, run.frames):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(run.joints_2d, runs[0].joints_2d)
        np.testing.assert_array_equal(run.visibility, runs[0].visibility)


@pytest.mark.parametrize("kind", [k for k in VARIANT_KINDS if k != "flip"])  # a flip has no params
def test_different_seeds_give_different_params(kind):
    params = [sample_variant(np.random.default_rng(s), 1, [kind], None, 1, (W, H), FPS).ops[0].params for s in range(6)]
    assert any(p != params[0] for p in params[1:]), params


def test_to_dict_from_dict_round_trip_is_exact():
    for seed in range(20):
        v = sample_variant(np.random.default_rng(seed), seed + 1, VARIANT_KINDS, None, 4, (384, 216), 30.0)
        data = json.loads(json.dumps(v.to_dict()))
        assert ImageVariant.from_dict(data) == v
        assert ImageVariant.from_dict(data).to_dict() == v.to_dict()
        assert data["index"] == seed + 1 and [op["kind"] for op in data["ops"]] == list(v.kinds)
    none = ImageVariant(0)
    assert none.to_dict() == {"index": 0, "ops": []} and ImageVariant.from_dict(none.to_dict()) == none
    assert none.label == "none"


def test_from_dict_rejects_unknown_kinds_and_bad_fields():
    with pytest.raises(ValueError, match=r"ops\[0\].*'blur'.*allowed kinds: flip, crop, rescale"):
        ImageVariant.from_dict({"index": 1, "ops": [{"kind": "blur", "radius": 2}]})
    crop = {"kind": "crop", "x0": 0.0, "y0": 0.0, "width": 10.0, "height": 10.0, "out_width": 10, "out_height": 10}
    with pytest.raises(ValueError, match=r"ops\[0\].*'pad' = 'mirror'; expected one of edge, black"):
        ImageVariant.from_dict({"index": 1, "ops": [{**crop, "pad": "mirror", "aim": "frame"}]})
    with pytest.raises(ValueError, match=r"missing field\(s\) pad, aim"):
        ImageVariant.from_dict({"index": 1, "ops": [crop]})
    with pytest.raises(ValueError, match=r"unknown field\(s\) zoom; allowed fields: k"):
        ImageVariant.from_dict({"index": 1, "ops": [{"kind": "frame_drop", "k": 2, "zoom": 2}]})
    with pytest.raises(ValueError, match="quality"):
        ImageVariant.from_dict({"index": 1, "ops": [{"kind": "jpeg", "quality": 101}]})
    with pytest.raises(ValueError, match="more than once"):
        ImageVariant.from_dict({"index": 1, "ops": [{"kind": "flip"}, {"kind": "flip"}]})


def test_ops_are_kept_in_canonical_order():
    v = ImageVariant(2, (VariantOp("jpeg", {"quality": 50}), VariantOp("flip", {}), VariantOp("frame_drop", {"k": 2})))
    assert v.kinds == ("frame_drop", "flip", "jpeg") and v.label == "frame_drop+flip+jpeg"
    assert sorted(VARIANT_KINDS) == sorted(CANONICAL_ORDER)


def test_sample_variant_index_0_count_and_weights():
    rng = np.random.default_rng(3)
    assert sample_variant(rng, 0, VARIANT_KINDS, None, 3, (W, H), FPS) == ImageVariant(0, ())
    seen = set()
    weights = [0.0 if k in ("h264", "crop") else 1.0 for k in VARIANT_KINDS]
    for i in range(1, 150):
        v = sample_variant(rng, i, VARIANT_KINDS, weights, 3, (W, H), FPS)
        assert len(set(v.kinds)) == 3 and v.index == i
        assert list(v.kinds) == sorted(v.kinds, key=CANONICAL_ORDER.index)
        seen.update(v.kinds)
    assert seen == set(VARIANT_KINDS) - {"h264", "crop"}
    with pytest.raises(ValueError, match="unknown kind 'sharpen'.*allowed kinds: flip"):
        sample_variant(rng, 1, ["flip", "sharpen"], None, 1, (W, H), FPS)
    with pytest.raises(ValueError, match=r"ops_per_variant must be in \[1, 9\]"):
        sample_variant(rng, 1, VARIANT_KINDS, weights, 10, (W, H), FPS)


def test_bad_input_names_the_argument_and_shapes():
    frames, joints_2d, visibility, _ = dot_clip()
    flip = one_op("flip")
    bad = [*frames[:3], frames[3].astype(np.float32), *frames[4:]]
    with pytest.raises(ValueError, match=r"frames\[3\] is \(96, 160, 3\) float32; expected shape \(H, W, 3\) uint8"):
        apply_variant(flip, bad, K, joints_2d, visibility, FPS)
    with pytest.raises(ValueError, match=r"frames\[1\] has shape \(96, 80, 3\); expected \(96, 160, 3\)"):
        apply_variant(flip, [frames[0], frames[1][:, :80]], K, joints_2d[:2], visibility[:2], FPS)
    with pytest.raises(ValueError, match=r"joints_2d has shape \(9, 24, 2\); expected \(10, J, 2\)"):
        apply_variant(flip, frames, K, joints_2d[:9], visibility, FPS)
    with pytest.raises(ValueError, match=r"visibility has shape \(10, 23\); expected \(10, 24\)"):
        apply_variant(flip, frames, K, joints_2d, visibility[:, :23], FPS)


def test_unvaried_variant_returns_the_frames_and_geometry():
    frames, joints_2d, visibility, _ = dot_clip()
    out = apply_variant(ImageVariant(0), frames, K, joints_2d, visibility, FPS)
    assert all(a is b for a, b in zip(out.frames, frames)) and out.fps == FPS and not out.flipped
    assert out.image_size == (W, H)
    np.testing.assert_array_equal(out.frame_indices, np.arange(T))
    np.testing.assert_array_equal(out.intrinsics, K)
    np.testing.assert_array_equal(out.joints_2d, joints_2d)


# --------------------------------------------------------------------------- geometry


def test_flip_twice_is_the_identity_and_dots_land_on_the_mirror_joint():
    frames, joints_2d, visibility, points = dot_clip()
    once = apply_variant(one_op("flip"), frames, K, joints_2d, visibility, FPS)
    assert once.flipped and once.image_size == (W, H)
    # joint j of the mirrored motion shows source joint m[j]'s dot
    assert assert_dots_at(once, PALETTE[list(MIRROR_INDICES)]) == T * NUM_JOINTS
    # the mirrored scene (x -> -x, joints swapped) projects through the new K onto the new 2D
    mirrored = points[:, list(MIRROR_INDICES)] * np.array([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(project(once.intrinsics, mirrored), once.joints_2d, atol=1e-9)
    twice = apply_variant(one_op("flip"), once.frames, once.intrinsics, once.joints_2d, once.visibility, FPS)
    for a, b in zip(twice.frames, frames):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(twice.joints_2d, joints_2d, atol=1e-12)
    np.testing.assert_allclose(twice.intrinsics, K, atol=1e-12)


def test_crop_moves_dots_intrinsics_and_visibility_together():
    frames, joints_2d, visibility, points = dot_clip()
    # a 1.25x zoom shifted right and up: the left columns and the bottom leave the frame
    crop = one_op("crop", x0=45.5, y0=-6.0, width=W / 1.25, height=H / 1.25, out_width=W, out_height=H,
                  pad="black", aim="left")  # fmt: skip
    out = apply_variant(crop, frames, K, joints_2d, visibility, FPS)
    assert out.image_size == (W, H) and out.frames[0].shape == (H, W, 3)
    np.testing.assert_allclose(out.intrinsics[0, 0], FOCAL * 1.25)
    np.testing.assert_allclose(out.intrinsics[:2, 2], (np.array([W / 2, H / 2]) - [45.5, -6.0]) * 1.25)
    np.testing.assert_allclose(project(out.intrinsics, points), out.joints_2d, atol=1e-9)
    u, v = out.joints_2d[..., 0], out.joints_2d[..., 1]
    outside = (u < 0) | (u >= W) | (v < 0) | (v >= H)
    assert outside.any() and (~outside).sum() > T * 8
    np.testing.assert_array_equal(out.visibility, np.where(outside, 0.0, 1.0))
    assert assert_dots_at(out, PALETTE) == (~outside).sum()


def test_sampled_crops_keep_dots_on_joints_and_a_share_cut_the_person():
    frames, joints_2d, visibility, _ = dot_clip(3)
    aims, cut = [], 0
    for seed in range(30):
        v = sample_variant(np.random.default_rng(seed), 1, ["crop"], None, 1, (W, H), FPS, joints_2d=joints_2d)
        p = v.ops[0].params
        zoom = W / p["width"]
        assert 1.0 <= zoom <= 1.6 + 1e-6 and abs(p["height"] * zoom - H) < 1e-3
        assert abs(p["x0"] + p["width"] / 2 - W / 2) <= 0.2 * W + 1e-3
        out = apply_variant(v, frames, K, joints_2d, visibility, FPS)
        assert_dots_at(out, PALETTE)
        aims.append(p["aim"])
        cut += p["aim"] != "frame" and bool((out.visibility == 0).any())
    aimed = sum(a != "frame" for a in aims)
    assert 4 <= aimed <= 18 and cut >= 0.8 * aimed, aims


def test_frame_drop_keeps_every_kth_frame():
    frames, joints_2d, visibility, _ = dot_clip()
    out = apply_variant(one_op("frame_drop", k=2), frames, K, joints_2d, visibility, FPS)
    np.testing.assert_array_equal(out.frame_indices, [0, 2, 4, 6, 8])
    assert out.fps == 15.0 and len(out.frames) == 5 and out.frames[1] is frames[2]
    np.testing.assert_array_equal(out.joints_2d, joints_2d[::2])
    three = apply_variant(one_op("frame_drop", k=3), frames, K, joints_2d, visibility, FPS)
    np.testing.assert_array_equal(three.frame_indices, [0, 3, 6, 9])
    assert three.fps == 10.0 and three.visibility.shape == (4, NUM_JOINTS)


# --------------------------------------------------------------------------- pixels


def test_h264_is_real_lossy_and_rate_dependent():
    assert video_encoder() == "libx264"
    frames = textured_clip(24)
    errors = []
    for bitrate in (2_000_000, 60_000):
        op = one_op("h264", codec="libx264", bitrate=bitrate, gop=30, preset="veryfast")
        out = apply_variant(op, frames, K, np.zeros((24, 1, 2)), np.ones((24, 1)), FPS)
        assert len(out.frames) == 24 and all(f.shape == (H, W, 3) and f.dtype == np.uint8 for f in out.frames)
        errors.append(np.mean([np.abs(a.astype(int) - b).mean() for a, b in zip(out.frames, frames)]))
    assert 0 < errors[0] < 12 and errors[1] > errors[0] + 0.5, errors
    # an odd size goes through (yuv420p pads to even and crops back)
    odd = [f[:95, :157] for f in frames[:5]]
    out = apply_variant(one_op("h264", codec="libx264", bitrate=500_000, gop=5, preset="veryfast"), odd, K,
                        np.zeros((5, 1, 2)), np.ones((5, 1)), FPS)  # fmt: skip
    assert [f.shape for f in out.frames] == [(95, 157, 3)] * 5


@pytest.mark.parametrize("kind", ["jpeg", "sensor_noise", "defocus", "motion_blur", "color", "rescale"])
def test_appearance_ops_keep_shape_and_geometry_and_change_pixels(kind):
    frames = textured_clip()
    _, joints_2d, visibility, _ = dot_clip()
    for seed in range(3):
        v = sample_variant(np.random.default_rng(seed), 1, [kind], None, 1, (W, H), FPS)
        out = apply_variant(v, frames, K, joints_2d, visibility, FPS)
        assert len(out.frames) == T and out.image_size == (W, H) and out.fps == FPS and not out.flipped
        for a, b in zip(out.frames, frames):
            assert a.shape == b.shape and a.dtype == np.uint8
        assert np.mean([np.abs(a.astype(int) - b).mean() for a, b in zip(out.frames, frames)]) > 0.3, v
        np.testing.assert_array_equal(out.intrinsics, K)
        np.testing.assert_array_equal(out.joints_2d, joints_2d)
        np.testing.assert_array_equal(out.visibility, visibility)
        np.testing.assert_array_equal(out.frame_indices, np.arange(T))


def test_sensor_noise_grows_with_signal():
    flat = [np.full((H, W, 3), level, np.uint8) for level in (20, 220)]
    op = one_op("sensor_noise", sigma=8.0, shot_fraction=0.9, seed=5)
    out = apply_variant(op, flat, K, np.zeros((2, 1, 2)), np.ones((2, 1)), FPS)
    dark, bright = (f.astype(float).std() for f in out.frames)
    assert 2.0 < dark < bright < 12.0


def test_occluder_covers_pixels_and_hides_the_joints_under_it():
    frames, joints_2d, visibility, _ = dot_clip()
    target = joints_2d[0, 9]  # the box moves from joint 9 to where joint 9 sits 9 frames later (it drifts 1 px/frame)
    box = [[-7.0, -7.0], [7.0, -7.0], [7.0, 7.0], [-7.0, 7.0]]
    op = one_op("occluder", shape="box", polygons=[box], start=target.tolist(), end=joints_2d[-1, 9].tolist(),
                color=[200, 10, 10], texture="flat", noise_sigma=0.0, seed=1)  # fmt: skip
    out = apply_variant(op, frames, K, joints_2d, visibility, FPS)
    for i, frame in enumerate(out.frames):
        np.testing.assert_array_equal(colour_at(frame, joints_2d[i, 9]), [200, 10, 10])
        assert (frame != frames[i]).any(axis=-1).sum() > 100
    assert np.all(out.visibility[:, 9] == 0) and out.visibility.sum() == visibility.sum() - T
    assert_dots_at(out, PALETTE)  # every joint left visible still shows its own dot
    # sampled occluders aimed at the person hide some joints, and noisy ones stay deterministic
    hidden = 0
    for seed in range(10):
        v = sample_variant(np.random.default_rng(seed), 1, ["occluder"], None, 1, (W, H), FPS, joints_2d=joints_2d)
        out = apply_variant(v, frames, K, joints_2d, visibility, FPS)
        assert any((a != b).any() for a, b in zip(out.frames, frames))
        hidden += bool((out.visibility == 0).any())
    assert hidden >= 7


def test_crop_resamples_at_pixel_centres():
    # a ramp of 8 levels a pixel: bilinear resampling reproduces it exactly, so a half-pixel slip shows
    ramp = np.broadcast_to((8 * np.arange(30) + 8).astype(np.uint8)[None, :, None], (20, 30, 3)).copy()
    crop = one_op("crop", x0=3.0, y0=2.0, width=12.5, height=10.0, out_width=25, out_height=20, pad="edge", aim="frame")
    out = apply_variant(crop, [ramp], K, np.zeros((1, 1, 2)), np.ones((1, 1)), FPS)
    u_source = (np.arange(25) + 0.5) / 2.0 + 3.0  # output pixel centre -> continuous source u
    expected = 8 * (u_source - 0.5) + 8
    np.testing.assert_allclose(out.frames[0][5, :, 0], expected, atol=1.0)
