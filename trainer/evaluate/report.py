"""The evaluation report: ``report.html`` (offline, no scripts) and the PNGs it shows.

- ``mpjpe_by_category.png``: root-aligned position error per category, every method;
- ``acceleration_over_time.png``: per-frame acceleration error across the longest
  evaluated clip (up to 240 frames): raw, the best filter, SmoothNet-style, refiner;
- ``loss_curves.png``: training and validation loss from the run's ``metrics.jsonl``;
- ``sticks_<category>.png``: one clip per category, clean / noisy / refined stick
  figures from the side at three moments.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.skeleton import PARENTS

COLOURS = {
    "raw": "#999999",
    "one_euro": "#8c6bb1",
    "savitzky_golay": "#41ab5d",
    "gaussian": "#fd8d3c",
    "smoothnet": "#4292c6",
    "refiner": "#cb181d",
    "clean": "#222222",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path.name


def mpjpe_chart(result: dict, out: Path) -> str:
    plt = _plt()
    methods = result["methods"]
    categories = [c for c in ("idle", "locomotion", "dynamic", "edge-case", "unknown") if c in result["metrics"]["raw"]]
    categories.append("all")
    fig, ax = plt.subplots(figsize=(9, 4))
    width = 0.8 / len(methods)
    for k, method in enumerate(methods):
        values = [result["metrics"][method].get(c, {}).get("mpjpe_mm", np.nan) for c in categories]
        ax.bar(np.arange(len(categories)) + k * width, values, width, label=method, color=COLOURS.get(method))
    ax.set_xticks(np.arange(len(categories)) + 0.4 - width / 2, categories)
    ax.set_ylabel("MPJPE (mm, root-aligned)")
    ax.legend(fontsize=8, ncol=3)
    ax.set_title(f"position error by category ({result['split']} split)")
    return _save(fig, out / "mpjpe_by_category.png")


def acceleration_chart(result: dict, outputs: dict, clips: dict, out: Path) -> str:
    from datagen.metrics import acceleration_error

    plt = _plt()
    clip = max(clips.values(), key=lambda c: c.num_frames)
    T = min(clip.num_frames, 240)
    clean = forward_kinematics(clip.clean_q[:T], clip.rest_offsets, clip.clean_root[:T]).positions
    filters = [m for m in ("one_euro", "savitzky_golay", "gaussian") if m in outputs]
    best_filter = min(filters, key=lambda m: result["metrics"][m]["all"]["mpjpe_mm"]) if filters else None
    fig, ax = plt.subplots(figsize=(9, 3.5))
    for method in [m for m in ("raw", best_filter, "smoothnet", "refiner") if m and m in outputs]:
        q, root = outputs[method][clip.clip_id]
        pred = forward_kinematics(q[:T], clip.rest_offsets, root[:T]).positions
        ax.plot(
            np.arange(1, T - 1),
            acceleration_error(pred, clean, per_frame=True),
            label=method,
            color=COLOURS.get(method),
            lw=1.2,
        )
    ax.set_xlabel("frame")
    ax.set_ylabel("acceleration error (mm/frame²)")
    ax.set_title(f"{clip.clip_id} ({clip.category}), {T} frames")
    ax.legend(fontsize=8)
    return _save(fig, out / "acceleration_over_time.png")


def loss_chart(run: Path, out: Path) -> str | None:
    path = run / "metrics.jsonl" if run.is_dir() else run.parent.parent / "metrics.jsonl"
    if not path.is_file():
        return None
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    train = [(r["step"], r["loss"]) for r in rows if "split" not in r]
    val = [(r["step"], r["loss"]) for r in rows if r.get("split") == "val"]
    if not train:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(*zip(*train), label="train", color="#4292c6")
    if val:
        ax.plot(*zip(*val), "o-", label="validation", color="#cb181d")
    ax.set_xlabel("step")
    ax.set_ylabel("weighted loss")
    ax.set_yscale("log")
    ax.legend()
    return _save(fig, out / "loss_curves.png")


def stick_chart(clip, outputs: dict, out: Path) -> str:
    plt = _plt()
    streams = {
        "clean": (clip.clean_q, clip.clean_root),
        "noisy": outputs["raw"][clip.clip_id],
        "refined": outputs["refiner"][clip.clip_id],
    }
    frames = sorted({0, clip.num_frames // 2, clip.num_frames - 1})
    fig, axes = plt.subplots(1, len(frames), figsize=(3.2 * len(frames), 3.6), squeeze=False)
    for ax, t in zip(axes[0], frames):
        for name, (q, root) in streams.items():
            p = forward_kinematics(q[t : t + 1], clip.rest_offsets, root[t : t + 1]).positions[0]
            colour = {"clean": COLOURS["clean"], "noisy": COLOURS["raw"], "refined": COLOURS["refiner"]}[name]
            for j, parent in enumerate(PARENTS):
                if parent >= 0:
                    ax.plot(
                        p[[parent, j], 1],
                        p[[parent, j], 2],
                        color=colour,
                        lw=2 if name == "clean" else 1.4,
                        label=name if j == 1 else None,
                    )
        ax.set_aspect("equal")
        ax.set_title(f"frame {t + 1}", fontsize=9)
        ax.set_xlabel("y (m)")
    axes[0][0].set_ylabel("z (m)")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"{clip.category}: {clip.clip_id}", fontsize=10)
    return _save(fig, out / f"sticks_{clip.category}.png")


def write_report(result: dict, outputs: dict, clips: dict, run: Path, out: Path) -> Path:
    images = [mpjpe_chart(result, out), acceleration_chart(result, outputs, clips, out)]
    loss = loss_chart(run, out)
    if loss:
        images.append(loss)
    seen = set()
    for clip in clips.values():
        if clip.category not in seen:
            seen.add(clip.category)
            images.append(stick_chart(clip, outputs, out))
    keys = (
        "mpjpe_mm",
        "pa_mpjpe_mm",
        "acceleration_error_mm",
        "foot_skating_mm_per_frame",
        "rotation_error_deg",
        "root_error_mm",
        "jitter",
    )
    rows = []
    for category in result["metrics"]["raw"]:
        for method in result["methods"]:
            m = result["metrics"][method].get(category)
            if m:
                rows.append(
                    "<tr>"
                    + f"<td>{html.escape(category)}</td><td>{method}</td><td>{m['clips']}</td>"
                    + "".join(f"<td>{m[k]:.2f}</td>" for k in keys)
                    + "</tr>"
                )
    smooth = result["over_smoothing"]
    tuning = "".join(
        f"<li>{name}: {html.escape(json.dumps(t['best']))} (on {t['tuned_on_clips']} validation clips)</li>"
        for name, t in result["filter_tuning"].items()
    )
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>mocap-refinery evaluation</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:3px 6px;font-size:13px;text-align:right}}img{{max-width:100%}}</style></head><body>
<h1>Evaluation of {html.escape(result["checkpoint"])}</h1>
<p>Step {result["step"]}, {len(result["clips"])} clips of the <b>{result["split"]}</b> split at {result["fps"]:g} fps.
Every method posed on: {html.escape(result["posed_on"])}.</p>
<table><tr><th>category</th><th>method</th><th>clips</th>{"".join(f"<th>{k}</th>" for k in keys)}</tr>{
        "".join(rows)
    }</table>
<p>Over-smoothing check on the fastest clips: refined joint speed is {smooth["speed_ratio"]:.2f}x the clean one
({"<b>flagged</b>: lower the acceleration weight and fine-tune" if smooth["flagged"] else "not flagged"});
every method on the same clips: {
        ", ".join(f"{html.escape(m)} {r:.2f}x" for m, r in smooth.get("speed_ratio_by_method", {}).items())
    }{
        ""
        if smooth.get("low_pass_ceiling") is None
        else f"; the clean motion through the model's own output low-pass keeps {smooth['low_pass_ceiling']:.2f}x, the most such a model can"
    }.</p>
<p>Filter parameters tuned on the validation split:</p><ul>{tuning}</ul>
<p>SmoothNet-style baseline trained for {result["smoothnet_steps"]} steps.</p>
{chr(10).join(f'<p><img src="{name}" alt="{name}"></p>' for name in images)}
</body></html>
"""
    from datagen.atomic_file import write_text_atomic

    write_text_atomic(out / "report.html", page)
    return out / "report.html"
