"""Quick-look PNGs of a body mesh: an orthographic numpy rasteriser, coloured by region.

Not a renderer for data (that is Blender's job): a way to eyeball a subject. Faces
are rasterised with a z-buffer (pixel centres tested against each face's edge
functions), flat-shaded with one directional light plus ambient, in the
appearance's colours (the shirt pattern is evaluated on the rest positions).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from datagen.scene.body.appearance import Appearance, shirt_pattern_mask
from datagen.scene.body.mesh import BodyMesh
from datagen.scene.body.regions import REGION_INDEX
from datagen.srgb import linear_to_srgb

# View name -> (camera forward (the looking direction), image right, image up).
VIEWS: dict[str, tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]] = {
    "front": ((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),  # at the face: the body's left on the right
    "left": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),  # from the body's left side
    "back": ((0.0, -1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "three_quarter": ((np.sqrt(0.5), np.sqrt(0.5), 0.0), (np.sqrt(0.5), -np.sqrt(0.5), 0.0), (0.0, 0.0, 1.0)),
    "top": ((0.0, 0.0, -1.0), (1.0, 0.0, 0.0), (0.0, -1.0, 0.0)),  # from above, the front at the top
}
BACKGROUND_RGB = (0.82, 0.84, 0.86)  # display sRGB


def region_colours(appearance: Appearance) -> np.ndarray:
    """(R, 3) linear-RGB colour of each region in REGION_NAMES order."""
    colours = {
        "skin": appearance.skin_rgb,
        "hair": appearance.hair_rgb,
        "eyes": appearance.eye_rgb,
        "eye_whites": appearance.eye_white_rgb,
        "lips": appearance.lip_rgb,
        "shirt": appearance.shirt_rgb,
        "legwear": appearance.legwear_rgb,
        "shoes": appearance.shoes_rgb,
    }
    return np.array([colours[name] for name in REGION_INDEX])


def render_view(
    mesh: BodyMesh,
    appearance: Appearance,
    view: str = "front",
    height_px: int = 512,
    vertices: np.ndarray | None = None,
    extent_m: tuple[float, float, float, float] | None = None,
) -> np.ndarray:
    """(H, W, 3) float display-sRGB image of the mesh seen orthographically from ``view``.

    Args:
        vertices: (V, 3) posed positions to draw instead of the rest pose (same topology).
        extent_m: (right_min, right_max, up_min, up_max) world window, metres; None fits the body.
    """
    forward, right, up = (np.array(a) for a in VIEWS[view])
    verts = mesh.vertices if vertices is None else np.asarray(vertices)
    u_all, v_all = verts @ right, verts @ up
    if extent_m is None:
        pad = 0.05
        extent_m = (u_all.min() - pad, u_all.max() + pad, min(v_all.min(), 0.0) - pad, v_all.max() + pad)
    u0, u1, v0, v1 = extent_m
    px = (v1 - v0) / height_px
    width_px = int(np.ceil((u1 - u0) / px))

    # Colour and shade per face.
    tri = verts[mesh.faces]  # (F, 3, 3)
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-12)
    light = -forward + 0.6 * up + 0.35 * right
    light /= np.linalg.norm(light)
    shade = 0.35 + 0.65 * np.clip(fn @ light, 0.0, 1.0)
    colours = region_colours(appearance)
    regions = mesh.face_regions
    face_col = colours[regions] * shade[:, None]  # (F, 3)
    front = fn @ forward < 0  # back faces are hidden by front faces of a closed mesh anyway

    # Rasterise: each face tests the pixel centres of its bounding box (faces bucketed by
    # box size so the candidate arrays stay small); the nearest hit per pixel wins.
    su = (tri @ right - u0) / px  # (F, 3) pixel coordinates
    sv = (v1 - tri @ up) / px
    depth3 = tri @ forward
    lo_u, lo_v = np.floor(su.min(axis=1)).astype(np.int64), np.floor(sv.min(axis=1)).astype(np.int64)
    size = np.maximum(np.ceil(su.max(axis=1)).astype(np.int64) - lo_u, np.ceil(sv.max(axis=1)).astype(np.int64) - lo_v)
    hit_pix, hit_depth, hit_face, hit_w = [], [], [], []
    bucket = np.ceil(np.log2(np.maximum(size, 1))).astype(np.int64)
    for b in np.unique(bucket[front]):
        faces_b = np.nonzero(front & (bucket == b))[0]
        n = 2 ** int(b) + 1
        oi, oj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        cu = lo_u[faces_b, None] + oi.ravel()[None]  # (Fb, n*n) candidate pixel columns
        cv = lo_v[faces_b, None] + oj.ravel()[None]
        pu, pv = cu + 0.5, cv + 0.5
        a_u, a_v = su[faces_b, 0, None], sv[faces_b, 0, None]
        e1u, e1v = su[faces_b, 1, None] - a_u, sv[faces_b, 1, None] - a_v
        e2u, e2v = su[faces_b, 2, None] - a_u, sv[faces_b, 2, None] - a_v
        det = e1u * e2v - e2u * e1v
        det = np.where(np.abs(det) < 1e-12, 1e-12, det)
        l1 = ((pu - a_u) * e2v - e2u * (pv - a_v)) / det
        l2 = (e1u * (pv - a_v) - (pu - a_u) * e1v) / det
        l0 = 1.0 - l1 - l2
        on_image = (cu >= 0) & (cu < width_px) & (cv >= 0) & (cv < height_px)
        inside = (l0 >= -1e-6) & (l1 >= -1e-6) & (l2 >= -1e-6) & on_image
        fi, ci = np.nonzero(inside)
        d = (l0 * depth3[faces_b, 0, None] + l1 * depth3[faces_b, 1, None] + l2 * depth3[faces_b, 2, None])[fi, ci]
        hit_pix.append(cv[fi, ci] * width_px + cu[fi, ci])
        hit_depth.append(d)
        hit_face.append(faces_b[fi])
        hit_w.append(np.stack([l0[fi, ci], l1[fi, ci], l2[fi, ci]], axis=1))
    pix, depth = np.concatenate(hit_pix), np.concatenate(hit_depth)
    face_hit, bary = np.concatenate(hit_face), np.concatenate(hit_w)
    order = np.lexsort((depth, pix))
    first = np.ones(len(order), dtype=bool)
    first[1:] = pix[order][1:] != pix[order][:-1]
    win = order[first]
    col = face_col[face_hit[win]]
    # The shirt pattern, evaluated on the rest-pose point under each pixel.
    shirt = regions[face_hit[win]] == REGION_INDEX["shirt"]
    if appearance.shirt_pattern != "solid" and shirt.any():
        rest = np.einsum("pk,pkc->pc", bary[win][shirt], mesh.vertices[mesh.faces[face_hit[win][shirt]]])
        on = shirt_pattern_mask(rest, appearance)
        idx = np.nonzero(shirt)[0][on]
        col[idx] = np.asarray(appearance.shirt_pattern_rgb) * shade[face_hit[win][idx], None]
    image = np.empty((height_px * width_px, 3))
    image[:] = BACKGROUND_RGB
    image[pix[win]] = linear_to_srgb(col)
    image = image.reshape(height_px, width_px, 3)
    floor_row = int(np.floor(v1 / px))  # where the floor z = 0 is, in a side view
    if up[2] == 1.0 and 0 <= floor_row < height_px:  # the floor line
        image[floor_row, np.all(image[floor_row] == BACKGROUND_RGB, axis=1)] = (0.55, 0.55, 0.58)
    return image


def save_body_preview(
    mesh: BodyMesh,
    appearance: Appearance,
    path: str | Path,
    views: tuple[str, ...] = ("front", "left", "back", "three_quarter"),
    height_px: int = 512,
    vertices: np.ndarray | None = None,
) -> Path:
    """Write a PNG with the requested views side by side; returns the path.

    ``vertices`` (V, 3) draws a posed copy (e.g. from ``skin_vertices``) instead of the rest pose.
    """
    import matplotlib.image  # a PNG writer without a figure

    verts = mesh.vertices if vertices is None else np.asarray(vertices)
    panels = []
    for view in views:
        _, right, up = (np.array(a) for a in VIEWS[view])
        u, v = verts @ right, verts @ up
        v_lo = min(v.min(), 0.0) if up[2] == 1.0 else v.min()  # side views keep the floor in frame
        extent = (u.min() - 0.05, u.max() + 0.05, v_lo - 0.05, v.max() + 0.05)
        panels.append(render_view(mesh, appearance, view, height_px, verts, extent))
        panels.append(np.full((height_px, 6, 3), 1.0))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(path, np.clip(np.concatenate(panels[:-1], axis=1), 0.0, 1.0))
    return path
