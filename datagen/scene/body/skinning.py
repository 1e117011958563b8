"""Skinning weights over the smpl24 joints and linear blend skinning.

A joint's rotation moves the bones that leave it, so each joint owns the segments
from itself to its children (the pelvis also owns the hip bar, the head segments
into the jaw, face and crown, each hand one to the fingertips, each foot one to the
toe tips, each ankle one to the heel). A vertex's raw weights are a softmax of its distance to each joint's
segments, with a temperature proportional to its distance to the nearest one
(so a blend zone is about one limb radius wide at every scale). Two rules keep the
limbs apart: a vertex may only take weight from the joints next to the joint it is
nearest to (the thigh never follows the other leg, the hand never the torso), and
trunk vertices fade out joints of the opposite side across the mid-plane. Weights
are diffused a few steps over the mesh to hide seams where the nearest joint
changes, cut to at most four per vertex and made exactly mirror-symmetric.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy import sparse

from datagen.kinematics import forward_kinematics
from datagen.scene.body.meshing import vertex_adjacency
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, MIRROR_INDICES, NUM_JOINTS, PARENTS

if TYPE_CHECKING:
    from datagen.scene.body.mesh import BodyMesh

MAX_INFLUENCES = 4
MIN_WEIGHT = 0.01  # smaller influences are dropped (they only blur rigid parts)
# Blend temperature = this fraction of the distance to the nearest bone.
TEMPERATURE_FRACTION = 0.22
DIFFUSION_STEPS = 4


def _neighbour_sets() -> list[np.ndarray]:
    """(J,) boolean masks: the joints a vertex nearest to joint j may be weighted to."""
    allowed: dict[str, tuple[str, ...]] = {
        "pelvis": ("pelvis", "spine1", "spine2", "left_hip", "right_hip"),
        "spine1": ("pelvis", "spine1", "spine2", "spine3", "left_hip", "right_hip"),
        "spine2": ("spine1", "spine2", "spine3", "left_collar", "right_collar"),
        "spine3": ("spine2", "spine3", "neck", "left_collar", "right_collar", "left_shoulder", "right_shoulder"),
        "neck": ("spine3", "neck", "head", "left_collar", "right_collar"),
        "head": ("neck", "head"),
    }
    for side in ("left", "right"):
        chain = {
            "collar": ("spine2", "spine3", "neck", f"{side}_collar", f"{side}_shoulder"),
            "shoulder": ("spine3", f"{side}_collar", f"{side}_shoulder", f"{side}_elbow"),
            "elbow": (f"{side}_shoulder", f"{side}_elbow", f"{side}_wrist"),
            "wrist": (f"{side}_elbow", f"{side}_wrist", f"{side}_hand"),
            "hand": (f"{side}_wrist", f"{side}_hand"),
            "hip": ("pelvis", f"{side}_hip", f"{side}_knee"),
            "knee": (f"{side}_hip", f"{side}_knee", f"{side}_ankle"),
            "ankle": (f"{side}_knee", f"{side}_ankle", f"{side}_foot"),
            "foot": (f"{side}_ankle", f"{side}_foot"),
        }
        for part, names in chain.items():
            allowed[f"{side}_{part}"] = names
    masks = []
    for name in JOINT_NAMES:
        m = np.zeros(NUM_JOINTS, dtype=bool)
        m[[JOINT_INDEX[n] for n in allowed[name]]] = True
        masks.append(m)
    return masks


ALLOWED = np.stack(_neighbour_sets())  # (J, J): ALLOWED[nearest, j]
_SIDE = np.array([1.0 if n.startswith("left_") else -1.0 if n.startswith("right_") else 0.0 for n in JOINT_NAMES])
_TRUNK = np.array([not n.startswith(("left_", "right_")) for n in JOINT_NAMES])


Segment = tuple[int, np.ndarray, np.ndarray]  # (owner joint, start (3,), end (3,)), metres


def bone_segments(joint_positions: np.ndarray, extras: dict[str, list[np.ndarray]]) -> list[Segment]:
    """(owner joint, start (3,), end (3,)) segments: each joint to each child, plus ``extras[name]`` end points."""
    segs = []
    for j, p in enumerate(PARENTS):
        if p >= 0:
            segs.append((p, joint_positions[p], joint_positions[j]))
    for name, ends in extras.items():
        for end in ends:
            segs.append((JOINT_INDEX[name], joint_positions[JOINT_INDEX[name]], np.asarray(end, dtype=float)))
    return segs


def segment_distances(points: np.ndarray, segments: list[Segment]) -> np.ndarray:
    """(V, J) distance from each point (V, 3) to the nearest segment owned by each joint (inf if none)."""
    d = np.full((len(points), NUM_JOINTS), np.inf)
    for owner, a, b in segments:
        ab = b - a
        t = np.clip((points - a) @ ab / max(float(ab @ ab), 1e-18), 0.0, 1.0)
        dist = np.linalg.norm(points - (a + t[:, None] * ab), axis=1)
        d[:, owner] = np.minimum(d[:, owner], dist)
    return d


def skinning_weights(
    vertices: np.ndarray,
    faces: np.ndarray,
    mirror: np.ndarray,
    joint_positions: np.ndarray,
    extras: dict[str, list[np.ndarray]],
    side_fade_m: float = 0.04,
) -> np.ndarray:
    """(V, 24) float64 weights of rest-pose ``vertices`` (V, 3); rows sum to 1, <= 4 non-zero.

    Args:
        faces: (F, 3) the mesh's triangles (for the diffusion).
        mirror: (V,) each vertex's mirror partner (weights come out mirror-symmetric).
        joint_positions: (24, 3) rest world joint positions, metres.
        extras: additional segment end points per joint (leaf joints need them).
        side_fade_m: half-width of the band around x = 0 where trunk vertices blend
            left- and right-side joints.
    """
    segs = bone_segments(joint_positions, extras)
    d = segment_distances(vertices, segs)  # (V, J)
    nearest = np.argmin(d, axis=1)
    d_min = d[np.arange(len(d)), nearest]
    tau = TEMPERATURE_FRACTION * np.maximum(d_min, 1e-3)
    w = np.exp(-(d - d_min[:, None]) / tau[:, None])
    mask = ALLOWED[nearest].astype(np.float64)
    # Trunk vertices: joints of the far side fade out across the mid-plane.
    x = vertices[:, 0]
    near_side = np.clip(0.5 + 0.5 * x / side_fade_m, 0.0, 1.0)  # 1 on the left, 0 on the right
    near_side = near_side * near_side * (3 - 2 * near_side)
    fade = np.where(_SIDE[None] > 0, near_side[:, None], np.where(_SIDE[None] < 0, 1.0 - near_side[:, None], 1.0))
    mask = mask * np.where(_TRUNK[nearest][:, None], fade, 1.0)
    w = _normalize(w * mask)

    # Diffuse over the mesh to smooth the seams where `nearest` switches, then re-apply the rules.
    adj = vertex_adjacency(faces, len(vertices))
    mean_op = sparse.diags(1.0 / np.asarray(adj.sum(axis=1)).ravel()) @ adj
    for _ in range(DIFFUSION_STEPS):
        w = 0.5 * w + 0.5 * (mean_op @ w)
    w = _normalize(w * (mask > 0))

    # Mirror symmetry: average with the partner's weights (left/right joints swapped),
    # then keep the 4 largest. A tie at the cut (a left/right pair on the mid-plane)
    # drops both, so the cut itself stays symmetric.
    w = 0.5 * (w + w[mirror][:, list(MIRROR_INDICES)])
    fifth = np.sort(w, axis=1)[:, -(MAX_INFLUENCES + 1)]
    cut = np.where((w > fifth[:, None]) & (w >= MIN_WEIGHT), w, 0.0)  # and no negligible tails
    empty = cut.sum(axis=1) == 0  # only if five or more joints tie for first: keep the first of them
    cut[empty, np.argmax(w[empty], axis=1)] = 1.0
    return _normalize(cut)


def _normalize(w: np.ndarray) -> np.ndarray:
    s = w.sum(axis=1, keepdims=True)
    return w / np.where(s > 0, s, 1.0)


def skin_vertices(
    mesh: BodyMesh,
    local_quat_wxyz: np.ndarray,
    root_translation: np.ndarray,
    offsets: np.ndarray | None = None,
    frames_per_chunk: int = 16,
) -> np.ndarray:
    """Linear blend skinning: (T, V, 3) posed vertex positions, metres.

    Args:
        mesh: a :class:`~datagen.scene.body.mesh.BodyMesh` (rest vertices, weights, rest joints).
        local_quat_wxyz: (T, 24, 4) local joint rotations, quat_wxyz.
        root_translation: (T, 3) world position of the pelvis.
        offsets: (24, 3) rest offsets for the forward kinematics; None uses the mesh's
            own (pass the mesh's offsets to reproduce its rest pose at identity).

    Each vertex moves with ``sum_j w_j (R_j (v - r_j) + p_j)``, where ``r_j`` is joint
    j's rest position in the mesh, ``R_j`` its global rotation and ``p_j`` its posed
    position. Identity rotations with ``root_translation = mesh.joint_positions[0]``
    return the rest mesh.
    """
    q = np.asarray(local_quat_wxyz, dtype=np.float64)
    root = np.asarray(root_translation, dtype=np.float64)
    if q.ndim != 3 or q.shape[1:] != (NUM_JOINTS, 4):
        raise ValueError(f"local_quat_wxyz must be (T, {NUM_JOINTS}, 4), got {q.shape}")
    offsets = mesh.offsets if offsets is None else np.asarray(offsets, dtype=np.float64)
    fk = forward_kinematics(q, offsets, root)
    rot = fk.rotations  # (T, J, 3, 3)
    trans = fk.positions - np.einsum("tjab,jb->tja", rot, mesh.joint_positions)  # (T, J, 3)
    affine = np.concatenate([rot.reshape(*rot.shape[:2], 9), trans], axis=-1)  # (T, J, 12)
    w = mesh.weights  # (V, J)
    v = mesh.vertices
    out = np.empty((q.shape[0], len(v), 3))
    for s in range(0, q.shape[0], frames_per_chunk):
        blended = np.einsum("vj,tjk->tvk", w, affine[s : s + frames_per_chunk])  # (t, V, 12)
        r = blended[..., :9].reshape(*blended.shape[:2], 3, 3)
        out[s : s + frames_per_chunk] = np.einsum("tvab,vb->tva", r, v) + blended[..., 9:]
    return out
