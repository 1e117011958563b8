"""The refiner that ships inside the package, and how a trained run becomes it.

``trainer/shipped_model/`` holds ``refiner.pt`` (a checkpoint slimmed to what refining and
evaluating need: weights, config, skeleton, frame rate, split and training identities;
no optimiser state), ``model_card.json`` (the facts, its SHA-256 among them) and
``MODEL_CARD.md`` (the same for people). ``Refiner.load()`` with no argument, ``trainer
refine INPUT --out OUT`` and ``make refine VIDEO=...`` use it; ``trainer ship RUN`` (what
``make model`` ends with) writes it.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from datagen.atomic_file import file_sha256

SHIPPED_DIR = Path(__file__).resolve().parent / "shipped_model"
CHECKPOINT_NAME, CARD_JSON_NAME, CARD_MD_NAME = "refiner.pt", "model_card.json", "MODEL_CARD.md"
BASELINES_NAME = "baselines.pt"  # the held-out evaluation's tuned filters and SmoothNet-style baseline
# What refining and evaluating read; the optimiser, scheduler and RNG states only matter to a resume.
KEPT_FIELDS = (
    "model", "config", "step", "fps", "skeleton", "split", "train_identities", "code_version",
    "parameters", "total_steps", "best_validation", "train_seconds", "machine", "detail_tuning", "members",
    "heading_tuning",
)  # fmt: skip


def shipped_checkpoint(folder: Path = SHIPPED_DIR) -> Path:
    """The shipped ``refiner.pt``; a clear error when this install has none."""
    path = folder / CHECKPOINT_NAME
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: this install ships no trained refiner; give a checkpoint or run folder "
            f"(`make model` trains and ships one from `make corpus`)"
        )
    return path


def read_card(folder: Path = SHIPPED_DIR) -> dict:
    """The shipped model card (``model_card.json``)."""
    path = folder / CARD_JSON_NAME
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no model card beside the shipped refiner")
    return json.loads(path.read_text())


def machine_description() -> str:
    """This machine's CPU model and the cores this process may use, as a model card states where it trained."""
    from datagen.version import cpu_model

    cores = len(os.sched_getaffinity(0))
    return f"{cpu_model()}, {cores} core{'s' if cores != 1 else ''}"


def ship(checkpoint: str | Path, facts: dict, folder: Path = SHIPPED_DIR, heldout_report: Path | None = None) -> dict:
    """Write ``checkpoint`` (a file or run folder) slimmed into ``folder`` with its model card;
    ``facts`` adds what the checkpoint cannot know (corpus, held-out table, limits); the baselines
    of ``heldout_report`` (its baselines.pt) go beside it, so ``make heldout-eval`` needs no
    corpus. Returns the card."""
    from datagen.atomic_file import write_text_atomic
    from trainer.checkpoint import load_checkpoint, save_state_atomic

    state = load_checkpoint(checkpoint)
    target = save_state_atomic({k: state[k] for k in KEPT_FIELDS if k in state}, folder / CHECKPOINT_NAME)
    tuning = state.get("detail_tuning")
    card = {
        "file": CHECKPOINT_NAME,
        "sha256": file_sha256(target),
        "bytes": target.stat().st_size,
        # the checkpoint validation chose (a tuned one's source: `trainer tune-detail` changes no weight)
        "selected_from": tuning["tuned_from"] if tuning else state["path"],
        "detail_tuning": tuning,
        "heading_tuning": state.get("heading_tuning"),  # trainer tune-heading: the estimator's heading bias
        "step": int(state["step"]),
        "parameters": state.get("parameters"),
        "config": state["config"],
        "fps": state.get("fps"),
        "code_version": state.get("code_version"),
        "train_seconds": state.get("train_seconds"),
        "machine": state.get("machine"),
        "best_validation": state.get("best_validation"),
        "training_clips": {k: len(v) for k, v in state.get("split", {}).items()},
        # an ensemble's runs (trainer ensemble): where each came from, its shape, steps and validation
        "members": [
            {k: m.get(k) for k in ("source", "step", "parameters", "best_validation", "train_seconds", "machine")}
            | {"config": m["config"]}
            for m in state["members"]
        ]
        if "members" in state
        else None,
        **facts,
    }
    if heldout_report is not None and (Path(heldout_report) / BASELINES_NAME).is_file():
        shutil.copyfile(Path(heldout_report) / BASELINES_NAME, folder / f".{BASELINES_NAME}.tmp")
        os.replace(folder / f".{BASELINES_NAME}.tmp", folder / BASELINES_NAME)
        card["baselines"] = {"file": BASELINES_NAME, "sha256": file_sha256(folder / BASELINES_NAME)}
    write_text_atomic(folder / CARD_JSON_NAME, json.dumps(card, indent=1) + "\n")
    write_text_atomic(folder / CARD_MD_NAME, card_markdown(card))
    return card


def corpus_facts(shard_paths: list, recipe: str) -> dict:
    """Clips and pair-frames per category of the shards a run trained from, for its model card."""
    from datagen.shards.reader import ShardReader
    from datagen.shards.validator import find_shard_files

    categories: dict[str, dict[str, int]] = {}
    for path in find_shard_files(shard_paths):
        with ShardReader(path) as reader:
            for clip in reader:
                row = categories.setdefault(clip.category, {"clips": 0, "frames": 0})
                row["clips"] += 1
                row["frames"] += clip.num_frames
    total = {
        "clips": sum(r["clips"] for r in categories.values()),
        "frames": sum(r["frames"] for r in categories.values()),
    }
    return {"recipe": recipe, "categories": dict(sorted(categories.items())) | {"all": total}}


def heldout_facts(report_dir: Path, command: str) -> dict:
    """The held-out table of a ``trainer eval`` report (every method, every category), for the card."""
    result = json.loads((Path(report_dir) / "metrics.json").read_text())
    if result.get("split") != "heldout":  # the card would call another split's table the held-out one
        raise ValueError(
            f"--heldout-report {report_dir}: a report on the {result.get('split')!r} split; the card's held-out "
            f"table comes from `trainer eval CKPT --shards ... data/heldout --split heldout`"
        )
    keep = ("mpjpe_mm", "pa_mpjpe_mm", "acceleration_error_mm", "foot_skating_mm_per_frame", "clips", "frames")
    return {
        "command": command,
        "split": result["split"],
        "metrics": {
            m: {c: {k: row[k] for k in keep} for c, row in result["metrics"][m].items()} for m in result["methods"]
        },
        "over_smoothing_speed_ratio": result["over_smoothing"]["speed_ratio_by_method"],
        "contact_head": result.get("contact_head"),
    }


def card_markdown(card: dict) -> str:
    """The model card for people: every fact of ``card`` in prose and tables."""
    config = card["config"]
    model, data, optim = config["model"], config["data"], config["optim"]
    hours = (card.get("train_seconds") or 0) / 3600
    lines = [
        "# The shipped refiner",
        "",
        f"`{card['file']}`, SHA-256 `{card['sha256']}` ({card['bytes'] / 2**20:.1f} MB), "
        f"{card.get('parameters') or 0:,} parameters, preset `{config['preset']}`: d_model {model['d_model']}, "
        f"{model['layers']} layers, {model['heads']} heads, window {data['window']} frames at "
        f"{card.get('fps') or 30:g} fps, contact head {'on' if model.get('contact_head') else 'off'}, "
        f"output low-pass sigma {model.get('output_sigma', 0)}.",
        "",
    ]
    members = card.get("members")
    if members:
        lines += [
            f"An ensemble of {len(members)} runs (`trainer ensemble`): every window is refined by each, and their "
            f"outputs (6D rotations, root, contact probabilities) are averaged; the shape above is the first's.",
            "",
            "| member | d_model x layers | parameters | steps | best validation MPJPE mm | training h |",
            "|---|---|---|---|---|---|",
        ]
        for m in members:
            shape, best = m["config"]["model"], m.get("best_validation") or {}
            lines.append(
                f"| `{m.get('source')}` | {shape['d_model']} x {shape['layers']} | {m.get('parameters') or 0:,} | "
                f"{m.get('step') or 0:,} | {best.get('mpjpe_mm', float('nan')):.1f} (step {best.get('step', '?')}) | "
                f"{(m.get('train_seconds') or 0) / 3600:.2f} |"
            )
        lines.append("")
    tuning = card.get("detail_tuning")
    if tuning:
        best = next(
            r for r in tuning["grid"] if (r["gain"], r["sigma"]) == (tuning["best"]["gain"], tuning["best"]["sigma"])
        )
        plain = next((r for r in tuning["grid"] if r["gain"] == 1.0), best)  # a grid without gain 1: no "before"
        over = f" of the {tuning['speed_category']} clips" if tuning.get("speed_category") else ""
        lines += [
            f"Detail gain {tuning['best']['gain']:g} over a Gaussian trend of sigma {tuning['best']['sigma']:g} frames "
            f"(`trainer tune-detail`, on {tuning['tuned_on_clips']} validation clips, {tuning.get('rule', 'by MPJPE')}: "
            f"mean MPJPE {plain['mpjpe_mm']:.1f} "
            f"-> {best['mpjpe_mm']:.1f} mm, acceleration error {plain['acceleration_error_mm']:.2f} -> "
            f"{best['acceleration_error_mm']:.2f}, speed ratio on the fastest quarter{over} {plain['speed_ratio']:.2f} -> "
            f"{best['speed_ratio']:.2f}; with gain 1 the output is the network's own).",
            "",
        ]
        root = tuning.get("root")
        if root:
            chosen = next(r for r in root["grid"] if r["root_sigma"] == root["best"])
            lines += [
                f"Root low-pass sigma {root['best']:g} frames (`trainer tune-detail`, {root['rule']}: acceleration "
                f"error {root['grid'][0]['acceleration_error_mm']:.2f} -> {chosen['acceleration_error_mm']:.2f}, the "
                f"root's fast speed {root['grid'][0]['root_speed_ratio']:.2f}x -> {chosen['root_speed_ratio']:.2f}x the "
                "truth's).",
                "",
            ]
    heading = card.get("heading_tuning")
    if heading:
        none = heading["grid"][0]
        chosen = next(r for r in heading["grid"] if r["order"] == heading["order"])
        what = "no correction" if heading["order"] is None else f"a Fourier series of order {heading['order']}"
        lines += [
            f"Heading correction: {what} of the refined heading relative to the camera (`trainer tune-heading`: "
            f"fitted on {heading['fitted_on_frames']:,} frames of {heading['fitted_on_clips']} training clips from "
            f"`{heading['estimator']}`, chosen on {heading['tuned_on_clips']} validation clips, {heading['rule']}: "
            f"MPJPE {none['mpjpe_mm']:.1f} -> {chosen['mpjpe_mm']:.1f} mm, pelvis yaw error {none['yaw_error_deg']:.1f} "
            f"-> {chosen['yaw_error_deg']:.1f} degrees). `trainer refine` applies it to shard and stream inputs from "
            "that estimator (they record their camera); `--no-heading-correction` leaves it out.",
            "",
        ]
    trained = "Its members trained up to" if members else "Trained"
    lines += [
        f"{trained} {card['step']:,} steps (batch {optim['batch_size']}, learning rate {optim['learning_rate']:g}) "
        f"in {hours:.2f} h on {card.get('machine', 'an unrecorded machine')}; code {card.get('code_version')}; "
        f"selected on the validation split only: {card.get('selection', 'the final checkpoint').rstrip('.')}.",
        "",
    ]
    corpus = card.get("corpus")
    if corpus:
        lines += [f"## Corpus\n\n{corpus.get('recipe', '')}\n", "| category | clips | pair-frames |", "|---|---|---|"]
        lines += [f"| {c} | {v['clips']} | {v['frames']} |" for c, v in corpus.get("categories", {}).items()]
        lines.append("")
    heldout = card.get("heldout")
    if heldout:
        lines += [
            "## Held-out table",
            "",
            heldout.get("command", ""),
            "",
            "| method | category | MPJPE mm | accel mm/frame² | skating mm/frame |",
            "|---|---|---|---|---|",
        ]
        for method, rows in heldout["metrics"].items():
            for category, row in rows.items():
                lines.append(
                    f"| {method} | {category} | {row['mpjpe_mm']:.1f} | {row['acceleration_error_mm']:.2f} | "
                    f"{row['foot_skating_mm_per_frame']:.2f} |"
                )
        lines.append("")
    if card.get("limits"):
        lines += ["## Known limits", "", *[f"- {limit}" for limit in card["limits"]], ""]
    if card.get("retrain"):
        lines += ["## Retraining", "", card["retrain"], ""]
    return "\n".join(lines)
