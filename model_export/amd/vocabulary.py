"""What the model knows (issue 8): the vocabulary card, what a prompt most likely means, and the calibrated badge.

Everything here is a function of the prepared data's index and of caption embeddings (unit vectors from
amd.text_encoder), so the studio can repeat it in the page from one file, `vocabulary.json`:

- **Card**: per content of the training split its takes, minutes and a few example captions; per style its
  takes and minutes; the dance styles.
- **Bank**: every distinct training caption with its content and style, and its embedding quantised to int8
  (round(127 e)), so the file stays small (~2 MB for ~5.6 k captions) and Python and TypeScript compute the
  very same similarities: sim(prompt, caption) = (q . e_prompt) / 127.
- **Understanding** of a prompt: the NEAREST most similar bank captions; content and style by a vote of the
  VOTE nearest weighted by similarity; and a badge from the top-1 similarity s: "known" if s >= t_known,
  "unknown" if s < t_unknown, "unsure" between.
- **Calibration** (not guessed): known prompts are the held-out phrasings (captions of test takes written
  with phrasings that never occur in training captions), unknown prompts are hand-written actions outside the
  corpus (testdata/prompts/outside_corpus.txt). Each set is split by index parity: thresholds are chosen on
  the even half and precision / recall are reported on the odd half. t_known is the lowest threshold whose
  "known" calls on the even half are >= 99 % right; t_unknown the highest threshold that still leaves >= 95 %
  of the even half's known prompts at or above it (so few real requests are called unknown). If the two
  cross, both sit at the midpoint and there is no "unsure" band.
- **Grounding** of a prompt (what the denoiser and E_D see, when the manifest names it): the prompt's embedding
  pulled halfway toward the softmax-weighted mean of its nearest bank captions (`ground`). The networks were
  trained on the bank's captions only; a phrasing they never saw lands between them in MiniLM's space, and
  the pull brings it back to where the training captions of the same action lie. Measured on the shipped
  model c395f5041d35, 352 test windows, content accuracy of seen captions / held-out phrasings (loss):
  none 0.781 / 0.665 (14.9 %); top-1 snap 0.773 / 0.716 (7.4 %); 5 nearest, temperature 0.05, keep 0.3, 0.4,
  0.5: 0.795 / 0.727, 0.795 / 0.724, 0.795 / 0.730 (8.2 %); keep 0.7: 0.793 / 0.699; 10 nearest keep 0.5:
  0.790 / 0.724; 20 nearest: 0.787 / 0.713; temperature 0.1: 0.787 / 0.722.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

NEAREST = 5
VOTE = 10
TARGET_PRECISION = 0.99
TARGET_KNOWN_KEPT = 0.95
EXAMPLES_PER_CONTENT = 3
BADGES = ("known", "unsure", "unknown")
FPS = 20
# `ground`'s parameters (the manifest's "grounding"), measured in the module doc
GROUNDING: dict[str, Any] = {"nearest": 5, "temperature": 0.05, "keep": 0.5}
OUTSIDE_PROMPTS = Path(__file__).resolve().parents[2] / "testdata" / "prompts" / "outside_corpus.txt"

Embed = Callable[[list[str]], np.ndarray]


def read_prompt_list(path: Path = OUTSIDE_PROMPTS) -> list[str]:
    """One prompt per line; blank lines and '#' comments skipped."""
    lines = (line.strip() for line in path.read_text(encoding="utf-8").splitlines())
    return [line for line in lines if line and not line.startswith("#")]


def vocabulary_card(takes: Sequence[dict]) -> dict:
    """Contents and styles the model was trained on (training split), with take counts and minutes."""
    contents: dict[str, dict] = {}
    styles: dict[str, dict] = {}
    dance: set[str] = set()
    for t in takes:
        if t["split"] != "train":
            continue
        minutes = t["n_frames"] / FPS / 60
        c = contents.setdefault(t["content"], {"takes": 0, "minutes": 0.0, "examples": []})
        c["takes"] += 1
        c["minutes"] += minutes
        for caption in t["captions"]:
            if len(c["examples"]) < EXAMPLES_PER_CONTENT and caption not in c["examples"]:
                c["examples"].append(caption)
        s = styles.setdefault(t["style"], {"takes": 0, "minutes": 0.0})
        s["takes"] += 1
        s["minutes"] += minutes
        if t["content"] == "dance":
            dance.add(t["style"])
    for d in (*contents.values(), *styles.values()):
        d["minutes"] = round(d["minutes"], 2)
    return {
        "contents": dict(sorted(contents.items())),
        "styles": dict(sorted(styles.items())),
        "dance_styles": sorted(dance),
    }


def caption_bank(takes: Sequence[dict]) -> tuple[list[str], list[str], list[str]]:
    """Distinct training captions, in first-seen order, with the content and style of their take."""
    seen: dict[str, tuple[str, str]] = {}
    for t in takes:
        if t["split"] == "train":
            for caption in t["captions"]:
                seen.setdefault(caption, (t["content"], t["style"]))
    captions = list(seen)
    return captions, [seen[c][0] for c in captions], [seen[c][1] for c in captions]


def quantise(embeddings: np.ndarray) -> np.ndarray:
    """Unit vectors -> int8 round(127 e); |e_i| <= 1 so nothing clips."""
    return np.clip(np.rint(np.asarray(embeddings, dtype=np.float64) * 127), -127, 127).astype(np.int8)


def similarities(bank_q: np.ndarray, prompt_emb: np.ndarray) -> np.ndarray:
    """(N,) cosine similarity of one prompt to every bank caption, through the int8 bank."""
    return (bank_q.astype(np.float32) @ np.asarray(prompt_emb, dtype=np.float32)) / np.float32(127)


def roc_auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """Probability that a random known prompt scores above a random unknown one (ties count half)."""
    pos, neg = np.asarray(pos, dtype=np.float64), np.asarray(neg, dtype=np.float64)
    if not len(pos) or not len(neg):
        return float("nan")
    greater = (pos[:, None] > neg[None, :]).sum()
    ties = (pos[:, None] == neg[None, :]).sum()
    return float((greater + 0.5 * ties) / (len(pos) * len(neg)))


def choose_thresholds(known: np.ndarray, unknown: np.ndarray) -> tuple[float, float]:
    """(t_unknown, t_known) from top-1 similarities of known and unknown prompts (rules in the module doc)."""
    known, unknown = np.sort(np.asarray(known, dtype=np.float64)), np.asarray(unknown, dtype=np.float64)
    t_known = float(known.max()) + 1e-6  # nothing is "known" if no threshold reaches the precision
    for t in np.unique(np.concatenate([known, unknown])):
        tp, fp = int((known >= t).sum()), int((unknown >= t).sum())
        if tp and tp / (tp + fp) >= TARGET_PRECISION:
            t_known = float(t)
            break
    # the largest t with at least TARGET_KNOWN_KEPT of the known prompts at or above it
    t_unknown = float(known[int(np.floor((1 - TARGET_KNOWN_KEPT) * len(known)))])
    if t_unknown > t_known:
        t_unknown = t_known = (t_unknown + t_known) / 2
    return t_unknown, t_known


def badge(sim: float, t_unknown: float, t_known: float) -> str:
    return "known" if sim >= t_known else "unknown" if sim < t_unknown else "unsure"


def badge_figures(known: np.ndarray, unknown: np.ndarray, t_unknown: float, t_known: float) -> dict:
    """Precision and recall of the "known" and of the "unknown" calls on one set of prompts."""
    kb = [badge(float(s), t_unknown, t_known) for s in known]
    ub = [badge(float(s), t_unknown, t_known) for s in unknown]

    def pr(label: str, own: list[str], other: list[str]) -> dict:
        tp, fp = own.count(label), other.count(label)
        return {
            "precision": round(tp / (tp + fp), 4) if tp + fp else None,
            "recall": round(tp / len(own), 4) if own else None,
        }

    return {
        "known": pr("known", kb, ub),
        "unknown": pr("unknown", ub, kb),
        "unsure_share": round((kb.count("unsure") + ub.count("unsure")) / max(1, len(kb) + len(ub)), 4),
    }


def top1(bank_q: np.ndarray, prompts_emb: np.ndarray) -> np.ndarray:
    """(P,) best similarity of each prompt; the same float32 arithmetic as `similarities`, all prompts at once."""
    sims = np.asarray(prompts_emb, dtype=np.float32) @ bank_q.astype(np.float32).T / np.float32(127)
    return sims.max(axis=1).astype(np.float64)


def calibrate(bank_q: np.ndarray, known_emb: np.ndarray, unknown_emb: np.ndarray) -> dict:
    """Thresholds from the even halves, figures on the odd halves, ROC-AUC on both."""
    k, u = top1(bank_q, known_emb), top1(bank_q, unknown_emb)
    t_unknown, t_known = choose_thresholds(k[0::2], u[0::2])
    return {
        "t_unknown": round(t_unknown, 6),
        "t_known": round(t_known, 6),
        "roc_auc_held_out_half": round(roc_auc(k[1::2], u[1::2]), 4),
        "roc_auc_all": round(roc_auc(k, u), 4),
        "held_out_half": badge_figures(k[1::2], u[1::2], t_unknown, t_known),
        "sizes": {"known": len(k), "unknown": len(u), "calibration_half": [len(k[0::2]), len(u[0::2])]},
    }


def known_prompts(takes: Sequence[dict]) -> list[str]:
    """Held-out phrasings: captions of test takes that use phrasings held out of every training caption."""
    out: dict[str, None] = {}
    for t in takes:
        for caption in t.get("heldout_captions", []):
            out[caption] = None
    return list(out)


def build_vocabulary(takes: Sequence[dict], embed: Embed, outside: Sequence[str] | None = None) -> dict:
    """The whole `vocabulary.json`: card, int8 bank, calibrated thresholds and the calibration figures."""
    captions, contents, styles = caption_bank(takes)
    bank_q = quantise(embed(captions))
    known = known_prompts(takes)
    unknown = list(outside if outside is not None else read_prompt_list())
    calibration = calibrate(bank_q, embed(known), embed(unknown))
    content_names = sorted(set(contents))
    style_names = sorted(set(styles))
    return {
        "card": vocabulary_card(takes),
        "thresholds": {"unknown": calibration["t_unknown"], "known": calibration["t_known"]},
        "calibration": calibration,
        "nearest": NEAREST,
        "vote": VOTE,
        "bank": {
            "captions": captions,
            "content_names": content_names,
            "style_names": style_names,
            "content": [content_names.index(c) for c in contents],
            "style": [style_names.index(s) for s in styles],
            "dim": int(bank_q.shape[1]),
            "int8_base64": base64.b64encode(bank_q.tobytes()).decode("ascii"),
        },
    }


def bank_array(vocab: dict) -> np.ndarray:
    bank = vocab["bank"]
    raw = np.frombuffer(base64.b64decode(bank["int8_base64"]), dtype=np.int8)
    return raw.reshape(len(bank["captions"]), bank["dim"])


def ground(prompt_emb: np.ndarray, bank_q: np.ndarray, nearest: int, temperature: float, keep: float) -> np.ndarray:
    """(E,) float64 unit vector: keep e + (1 - keep) m / |m|, normalised, where m is the mean of the `nearest` bank
    captions of highest similarity s (int8 / 127, ties in bank order) weighted by exp((s - s_max) / temperature)."""
    e = np.asarray(prompt_emb, dtype=np.float64)
    sims = similarities(bank_q, e).astype(np.float64)
    order = np.argsort(-sims, kind="stable")[:nearest]
    w = np.exp((sims[order] - sims[order[0]]) / temperature)
    m = (w / w.sum()) @ (bank_q[order].astype(np.float64) / 127)
    g = keep * e + (1 - keep) * m / np.linalg.norm(m)
    return g / np.linalg.norm(g)


def grounded(embeddings: np.ndarray, bank_q: np.ndarray | None, grounding: dict | None) -> np.ndarray:
    """(n, E) float32: every row through `ground` with the manifest's parameters; unchanged without grounding."""
    e = np.asarray(embeddings, dtype=np.float32)
    if grounding is None or bank_q is None:
        return e
    return np.stack([ground(row, bank_q, **grounding) for row in e]).astype(np.float32) if len(e) else e


def understand(vocab: dict, prompt_emb: np.ndarray, bank_q: np.ndarray | None = None) -> dict:
    """Nearest captions, likely content and style, similarity and badge of one prompt embedding."""
    bank = vocab["bank"]
    q = bank_array(vocab) if bank_q is None else bank_q
    sims = similarities(q, prompt_emb)
    order = np.argsort(-sims, kind="stable")
    votes_c: dict[int, float] = {}
    votes_s: dict[int, float] = {}
    for i in order[: vocab["vote"]]:
        w = max(float(sims[i]), 0.0)
        votes_c[bank["content"][i]] = votes_c.get(bank["content"][i], 0.0) + w
        votes_s[bank["style"][i]] = votes_s.get(bank["style"][i], 0.0) + w
    best = float(sims[order[0]])
    th = vocab["thresholds"]
    return {
        "nearest": [{"caption": bank["captions"][i], "similarity": round(float(sims[i]), 4)} for i in order[:NEAREST]],
        "content": bank["content_names"][max(votes_c, key=lambda k: (votes_c[k], -k))],
        "style": bank["style_names"][max(votes_s, key=lambda k: (votes_s[k], -k))],
        "similarity": round(best, 4),
        "badge": badge(best, th["unknown"], th["known"]),
    }


def write_vocabulary(vocab: dict, path: Path) -> None:
    path.write_text(json.dumps(vocab, separators=(",", ":")) + "\n", encoding="utf-8")
