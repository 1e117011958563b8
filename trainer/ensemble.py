"""Several trained refiners as one: each window refined by every member, their outputs averaged.

``trainer ensemble CKPT CKPT ... --out FILE`` writes one checkpoint that holds every member's
weights and config (``members``); :meth:`trainer.refine.refiner.Refiner.from_state` builds a
:class:`RefinerEnsemble` from it, and whatever refines a window (``trainer refine``, ``trainer
eval``, ``trainer tune-detail``, ``trainer ship``, footage) takes it as it takes one network.
Runs trained apart make partly different mistakes on the same input, so their mean is nearer the
truth than most members (measured on validation before an ensemble ships: README, the shipped
refiner). Members must share what the averaging and the scoring rely on: the skeleton, the frame
rate, the window, the data split (validation must stay unseen by every member) and the contact
head; the ensemble's own detail gain starts at 1, for ``trainer tune-detail`` to pick. An ensemble
given as a member gives its runs, so a new run can join a shipped ensemble whose run folders are gone.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

# What each member keeps of its run's checkpoint: enough to rebuild it and to say where it came from.
MEMBER_FIELDS = ("model", "config", "step", "parameters", "best_validation", "train_seconds", "machine", "code_version")


class RefinerEnsemble(nn.Module):
    """The mean of ``members``' outputs (RefinerNetworks of one window length) as one refiner network.

    ``config`` is the ensemble's ModelConfig (the first member's shape, the ensemble's detail gain)."""

    def __init__(self, members: list[nn.Module], config):
        super().__init__()
        self.members, self.config = nn.ModuleList(members), config

    @property
    def contact_head(self):
        """The first member's contact head where every member has one (refining only asks whether it exists)."""
        return self.members[0].contact_head if all(m.contact_head is not None for m in self.members) else None

    @property
    def view_input(self):
        return None  # members that take the camera's direction are refused when the ensemble is made

    def forward(self, noisy_rot6d, confidence, noisy_root, with_contacts: bool = False):
        """As RefinerNetwork.forward: (B, T, J, 6), (B, T, J), (B, T, 3) -> the members' mean 6D rotations
        and root; with ``with_contacts`` also (B, T, 2) logits of the members' mean contact probability."""
        outputs = [m(noisy_rot6d, confidence, noisy_root, with_contacts) for m in self.members]
        rot6d = torch.stack([o[0] for o in outputs]).mean(0)
        root = torch.stack([o[1] for o in outputs]).mean(0)
        if not with_contacts:
            return rot6d, root
        if self.contact_head is None:
            return rot6d, root, None
        probability = torch.stack([torch.sigmoid(o[2].float()) for o in outputs]).mean(0)
        return rot6d, root, torch.logit(probability, eps=1e-6)


def member_states(state: dict) -> list[dict]:
    """A loaded checkpoint -> the run states it contributes: itself, or an ensemble's members, each
    with the ensemble's skeleton, frame rate, split and training identities (a run added to an ensemble
    that ships without its members' run folders)."""
    if "members" not in state:
        return [state]
    shared = {k: state[k] for k in ("skeleton", "fps", "split", "train_identities", "code_version") if k in state}
    return [
        shared | member | {"path": f"{state['path']} member {i + 1} ({member.get('source', '?')})"}
        for i, member in enumerate(state["members"])
    ]


def ensemble_state(states: list[dict]) -> dict:
    """Loaded checkpoints (``trainer.checkpoint.load_checkpoint``) -> one ensemble checkpoint state.

    An ensemble among them gives its members (``member_states``). Refuses, naming the member, a run
    given twice, a causal one or one taking the camera's direction, or one differing from the first in
    skeleton, frame rate, window, split or contact head."""
    states = [m for s in states for m in member_states(s)]
    if len(states) < 2:
        raise ValueError(f"an ensemble needs 2 or more runs; got {len(states)}")
    from trainer.checkpoint import contents_digest

    first = states[0]
    seen: dict[str, str] = {}
    for s in states:
        # a run is its weights: the same file under two names, a copy, or a run folder beside its own
        # best.pt are one run
        key = contents_digest(s["model"])
        if key in seen:
            raise ValueError(
                f"{s['path']}: the same weights as {seen[key]} (step {s['step']}); each run joins an ensemble once"
            )
        seen[key] = str(s["path"])
        model = s["config"]["model"]
        if model.get("causal") or model.get("view_input"):
            raise ValueError(
                f"{s['path']}: a {'causal' if model.get('causal') else 'camera-view'} model; an ensemble averages "
                f"whole-clip refiners without the camera's direction (causal = false, view_input = false)"
            )
    checks = {
        "skeleton": lambda s: s["skeleton"],
        "fps": lambda s: s.get("fps", 30.0),
        "[data] window": lambda s: s["config"]["data"]["window"],
        # validation and test must be the same clips; training clips may differ by a pair one corpus build
        # found and another did not, as long as none is another member's validation or test clip (below)
        "split (validation and test clips)": lambda s: {
            k: v for k, v in (s.get("split") or {}).items() if k != "train"
        },
        "[model] contact_head": lambda s: bool(s["config"]["model"].get("contact_head")),
    }
    for name, get in checks.items():
        for s in states[1:]:
            if get(s) != get(first):
                raise ValueError(
                    f"{s['path']}: its {name} differs from {first['path']}'s; ensemble members must share it "
                    f"(runs trained on the same shards with the same [data] split and split_seed)"
                )
    unseen = {c for k, v in (first.get("split") or {}).items() if k != "train" for c in v}
    for s in states:
        leaked = sorted(unseen & set((s.get("split") or {}).get("train", ())))
        if leaked:
            raise ValueError(
                f"{s['path']}: trained on {len(leaked)} of {first['path']}'s validation or test clips "
                f"({', '.join(leaked[:3])}); ensemble members must share the same [data] split and split_seed"
            )
    # the detail step is tuned on the ensemble's own output (trainer tune-detail), not taken from a member
    config = {**first["config"], "model": {**first["config"]["model"], "detail_gain": 1.0, "root_sigma": 0.0}}
    members = [{k: s[k] for k in MEMBER_FIELDS if k in s} | {"source": str(s.get("source", s["path"]))} for s in states]
    state = {
        "members": members,
        "config": config,
        "step": max(int(s["step"]) for s in states),
        "skeleton": first["skeleton"],
        "fps": first.get("fps", 30.0),
        "split": None
        if first.get("split") is None
        else first["split"] | {"train": sorted({c for s in states for c in s["split"].get("train", ())})},
        "parameters": sum(int(s.get("parameters") or 0) for s in states),
        "train_seconds": sum(float(s.get("train_seconds") or 0.0) for s in states),
        "machine": first.get("machine"),
        # the code that trained the members, each once (an older ensemble's members carry its own)
        "code_version": ", ".join(dict.fromkeys(str(s.get("code_version")) for s in states)),
    }
    identities = [s.get("train_identities") for s in states]
    if all(i is not None for i in identities):  # what the held-out split must avoid: every member's training
        state["train_identities"] = {k: sorted({x for i in identities for x in i[k]}) for k in identities[0]}
    return state


def make_ensemble(checkpoints: list[str | Path], out: str | Path) -> dict:
    """Write the ensemble of ``checkpoints`` (files or run folders) to ``out``, atomically; returns its state."""
    from trainer.checkpoint import load_checkpoint, save_state_atomic

    state = ensemble_state([load_checkpoint(c) for c in checkpoints])
    save_state_atomic(state, Path(out))
    return state
