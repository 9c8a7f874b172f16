"""`amd evaluate`: the paper's Table 1 on our corpus (DESIGN.md section 6, issue 3 item 9).

Test split only; every embedding metric in the frozen evaluator's space (amd.eval.train_evaluator). Rows:

single       one prompt, one segment. Items: test windows (40..196 frames, full length), each with one of its
             take's (seen) test captions; GT = the real window, AMD = a one-block timeline of that caption at
             the window's length.
heldout_phrasings  the same items with one of the take's held-out phrasings as the prompt: GT (real motion,
             held-out text: the evaluator's own text generalisation) and AMD.
compound     two prompts joined. Items: the test split's compound pairs (prepare's motion-graph joins,
             amd.data.joins), cut around their seam to P' = min(P, COMPOUND_PREV_MAX) frames of take A and
             C' = min(C, max_frames - P') of take B, so that J (one generation of both) fits the model; GT = the
             real joined motion, AMD / J / I / F = a two-block timeline [caption of A, P'] [caption of B, C']
             with that seam mode (amd.core.timeline, H1's contract, batched across items).
             Embedding metrics take each of the two segments with its own caption (FlowMDM's per-segment
             evaluation); foot skating is over the whole sequence; Peak Jerk and AUJ over the 60-frame window
             centred on the seam (amd.eval.metrics.transition_jerk, GT_jerk = prepare's mean per-frame jerk of
             the real training takes).

Metrics (amd.eval.metrics): fid (against the whole test set's real embeddings of that table), r_precision top
1/2/3 (pools of 32), mm_dist, diversity, multimodality (generated rows; MM_SAMPLES generations of each of
MM_PROMPTS prompts), content_acc, style_acc (the evaluator's heads against the takes' labels), foot_skate,
peak_jerk and auj (compound). Repeats: every repeat draws its own items, captions and seeds; multimodality has
its own (fewer) repeats. Mean and 95 % interval as T2M (1.96 std / sqrt(n)).

Duration: E_D (duration.onnx) on the test takes' captions, top-1 and within one unit, against the per-content
median of the training takes (as `amd train` reports it).

Sections beside issue 3's tables: `vocabulary` (issue 8, amd.eval.vocabulary_eval: the badge's ROC-AUC and
precision / recall, content accuracy of generated held-out phrasings), `dance` (issue 7, amd.eval.dance: Beat
Align Score with the music slot against its masked and random controls; FID and diversity of dance) when the test
split has dance, and `previous` (given --previous, the metrics.json of the model this one replaces or was
fine-tuned from: whether each text-only figure's 95 % interval overlaps that model's).

Writes results/metrics.json and results/metrics.md (what it prints), and the headline figures into the evaluated
model's manifest.json as "evaluation" (`record_evaluation`; the version hash does not cover the manifest's other
fields, so the model's files and name stay what they were).
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..core.features import features_to_joints
from ..core.timeline import MODES, Sampling, Timeline, generate_timelines, texts_needed, to_features
from ..data.corpus import REPO_ROOT
from . import metrics
from .data import EvalData, load_eval_data, npz_member
from .generation import (
    DurationModel,
    ExportedModel,
    load_exported,
    make_denoiser,
    resolve_model_dir,
    timeline_spec,
)
from .train_evaluator import Evaluator, load_evaluator_config, load_or_train, resolve_data_dir

FPS = 20
COMPOUND_PREV_MAX = 96  # frames of take A before the seam (4.8 s); B gets up to max_frames - P'
RESULTS = REPO_ROOT / "results"
ROWS_SINGLE = ("GT", "AMD")
ROWS_COMPOUND = ("GT", *MODES)  # GT, AMD, J, I, F
METRICS = (
    "fid",
    "r_precision_top1",
    "r_precision_top2",
    "r_precision_top3",
    "mm_dist",
    "diversity",
    "multimodality",
    "content_acc",
    "style_acc",
    "foot_skate",
    "peak_jerk",
    "auj",
)


@dataclass(frozen=True)
class Protocol:
    repeats: int = 20
    mm_repeats: int = 5
    single_items: int = 128
    compound_items: int = 48
    mm_prompts: int = 10
    mm_compound_prompts: int = 6
    mm_samples: int = 11  # > metrics.MULTIMODALITY_PAIRS = 10, as T2M requires
    seed: int = 0
    dance_repeats: int = 5  # the dance section (amd.eval.dance); 0 = skip
    vocabulary_limit: int = 128  # held-out phrasings the vocabulary section generates (amd.eval.vocabulary_eval)


# ----------------------------------------------------------------------------- items


@dataclass
class Item:
    """One evaluation item: real features, the prompt(s), labels per segment, segment lengths."""

    features: np.ndarray  # (T, 263) raw
    prompts: list[str]
    frames: list[int]
    content: list[int]
    style: list[int]


def single_items(data: EvalData, windows: np.ndarray, rng: np.random.Generator, heldout: bool) -> list[Item]:
    out = []
    for w in windows.tolist():
        ti = int(data.windows[w][0])
        t = data.takes[ti]
        pool = t.get("heldout_captions", []) if heldout else t["captions"]
        prompt = pool[int(rng.integers(len(pool)))]
        f = data.window_features(w)
        out.append(Item(f, [prompt], [len(f)], [int(data.content_of[ti])], [int(data.style_of[ti])]))
    return out


@dataclass
class CompoundSet:
    pairs: list[dict]
    features: np.ndarray  # compound.npz features (memory-mapped)
    gt_jerk: float


def load_compound_set(data: EvalData) -> CompoundSet:
    entry = data.compound
    if not entry or not (data.folder / "compound.npz").is_file():
        raise FileNotFoundError(f"{data.folder}: no compound pairs; run `amd prepare` (it writes them)")
    pairs = [p for p in entry["pairs"] if p["split"] == "test"]
    return CompoundSet(pairs, npz_member(data.folder / "compound.npz", "features"), float(entry["gt_jerk_mean"]))


def compound_lengths(pair: dict, max_frames: int) -> tuple[int, int]:
    p = min(int(pair["prev_len"]), COMPOUND_PREV_MAX)
    c = min(int(pair["cur_len"]), (max_frames - p) // 4 * 4)
    return p, c


def compound_item(data: EvalData, cs: CompoundSet, pair: dict, rng: np.random.Generator, max_frames: int) -> Item:
    p, c = compound_lengths(pair, max_frames)
    f0 = int(pair["feature_range"][0]) + int(pair["prev_len"])  # the seam row
    feats = np.asarray(cs.features[f0 - p : f0 + c], dtype=np.float32)
    a, b = data.takes[pair["a"]], data.takes[pair["b"]]
    prompts = [
        a["captions"][int(rng.integers(len(a["captions"])))],
        b["captions"][int(rng.integers(len(b["captions"])))],
    ]
    return Item(
        feats,
        prompts,
        [p, c],
        [int(data.content_of[pair["a"]]), int(data.content_of[pair["b"]])],
        [int(data.style_of[pair["a"]]), int(data.style_of[pair["b"]])],
    )


# ----------------------------------------------------------------------------- generation


def spec_of(item: Item, seeds: Sequence[int], mode: str | None) -> dict:
    return timeline_spec(list(zip(item.prompts, item.frames, seeds, strict=True)), mode)


class Generator:
    """Timelines of the exported model, batched; text embeddings through the shared cache (MiniLM for new ones)."""

    def __init__(
        self,
        model: ExportedModel,
        denoise: Any,
        cache_path: str = "",
        batch: int = 64,
        sampling: Sampling | None = None,
    ) -> None:
        from ..text_encoder import EmbeddingCache

        self.model = model
        self.sampling = sampling or model.sampling
        self.denoise = denoise
        self.cache = EmbeddingCache(path=cache_path or None)
        self.batch = batch
        self.segments = 0  # segment-passes sampled (for the timing line)
        self.seconds = 0.0

    def texts(self, strings: Sequence[str], raw: bool = False) -> dict[str, np.ndarray]:
        """string -> the embedding the networks see (grounded as the manifest says), or MiniLM's with raw."""
        uniq = list(dict.fromkeys(strings))
        if not uniq:
            return {}
        e = self.cache.get_many(uniq)
        return dict(zip(uniq, e if raw else self.model.model_text(e), strict=True))

    def timelines(self, specs: list[dict], previous: list[Timeline | None] | None = None) -> list[Timeline]:
        texts = self.texts([s for spec in specs for s in texts_needed(spec)])
        out: list[Timeline] = []
        t0 = time.perf_counter()
        # sorted by total length so a batch pads little; results put back in order
        order = sorted(range(len(specs)), key=lambda i: sum(b["duration_s"] for b in specs[i]["blocks"]))
        results: dict[int, Timeline] = {}
        for s in range(0, len(order), self.batch):
            idx = order[s : s + self.batch]
            prev = [previous[i] for i in idx] if previous else None
            tls = generate_timelines(
                self.denoise,
                self.model.shape,
                self.sampling,
                [specs[i] for i in idx],
                texts,
                previous=prev,
                from_blocks=[None] * len(idx) if prev else None,
            )
            for i, tl in zip(idx, tls, strict=True):
                results[i] = tl
                self.segments += len(tl.units) - tl.reused + sum(1 for u in tl.units if u.mode == "F")
        out = [results[i] for i in range(len(specs))]
        self.seconds += time.perf_counter() - t0
        return out

    def features(self, tl: Timeline) -> np.ndarray:
        return to_features(tl.clip, self.model.mean, self.model.std).astype(np.float32)


def generate_rows(gen: Generator, items: list[Item], seeds: np.ndarray, modes: Sequence[str | None]) -> dict:
    """mode -> generated raw features per item. Two-block modes after AMD reuse AMD's first unit (same noise key)."""
    out: dict[str | None, list[np.ndarray]] = {}
    amd: list[Timeline | None] | None = None
    for mode in modes:
        specs = [spec_of(it, s, mode) for it, s in zip(items, seeds, strict=True)]
        reuse = amd if amd is not None and mode in ("I", "F") else None
        tls = gen.timelines(specs, reuse)
        if mode == "AMD":
            amd = list(tls)
        out[mode] = [gen.features(tl) for tl in tls]
    return out


# ----------------------------------------------------------------------------- metrics of one row


def _segments(items: list[Item], feats: list[np.ndarray]) -> tuple[list[np.ndarray], list[str], list[int], list[int]]:
    clips, prompts, content, style = [], [], [], []
    for it, f in zip(items, feats, strict=True):
        start = 0
        for p, n, c, s in zip(it.prompts, it.frames, it.content, it.style, strict=True):
            clips.append(f[start : start + n])
            prompts.append(p)
            content.append(c)
            style.append(s)
            start += n
    return clips, prompts, content, style


def row_metrics(
    ev: Evaluator,
    text_of: Callable[[list[str]], np.ndarray],
    items: list[Item],
    feats: list[np.ndarray],
    reference: np.ndarray,
    rng: np.random.Generator,
    gt_jerk: float | None,
) -> dict[str, float]:
    clips, prompts, content, style = _segments(items, feats)
    m = ev.motion(clips)
    t = ev.text(text_of(prompts))
    rp = metrics.r_precision(t, m["emb"], rng=rng)
    n_div = min(metrics.DIVERSITY_PAIRS, len(clips) - 1)
    joints = [features_to_joints(f) for f in feats]
    out = {
        "fid": metrics.fid(reference, m["emb"]),
        "r_precision_top1": float(rp[0]),
        "r_precision_top2": float(rp[1]),
        "r_precision_top3": float(rp[2]),
        "mm_dist": metrics.mm_dist(t, m["emb"]),
        "diversity": metrics.diversity(m["emb"], n_div, rng=rng),
        "content_acc": metrics.accuracy(m["content"], np.array(content)),
        "style_acc": metrics.accuracy(m["style"], np.array(style)),
        "foot_skate": float(np.mean([metrics.foot_skate_ratio(j) for j in joints])),
    }
    if gt_jerk is not None:
        tj = metrics.transition_jerk(joints, [[it.frames[0]] for it in items], gt_jerk=gt_jerk)
        out["peak_jerk"], out["auj"] = tj["peak_jerk"], tj["auj"]
    return out


def multimodality_of(
    ev: Evaluator, items: list[Item], feats: list[list[np.ndarray]], rng: np.random.Generator
) -> float:
    """feats[k][i]: sample k of item i; every segment of an item is one prompt of T2M's (P, K, D)."""
    per_sample = [ev.motion(_segments(items, f)[0])["emb"] for f in feats]  # K x (P, D)
    return metrics.multimodality(np.stack(per_sample, axis=1), rng=rng)


def summarise(values: dict[str, dict[str, list[float]]]) -> dict[str, dict[str, dict[str, float]]]:
    out: dict[str, dict[str, dict[str, float]]] = {}
    for row, per in values.items():
        out[row] = {}
        for name in METRICS:
            if per.get(name):
                mean, ci = metrics.mean_ci95(per[name])
                out[row][name] = {"mean": round(mean, 5), "ci95": round(ci, 5)}
    return out


# ----------------------------------------------------------------------------- duration


def duration_figures(model: ExportedModel, data: EvalData, text: dict[str, np.ndarray]) -> dict[str, float]:
    from ..model.duration import accuracy, baseline_predict, frames_to_class, median_baseline

    train = [t for t in data.takes if t["split"] == "train"]
    train_classes = frames_to_class([t["n_frames"] for t in train])
    table = median_baseline([t["content"] for t in train], train_classes)
    overall = sorted(train_classes.tolist())[(len(train_classes) - 1) // 2]
    caps, target, groups = [], [], []
    for t in data.takes:
        if t["split"] == "test":
            c = int(frames_to_class([t["n_frames"]])[0])
            caps += t["captions"]
            target += [c] * len(t["captions"])
            groups += [t["content"]] * len(t["captions"])
    pred = DurationModel(model).predict(model.model_text(np.stack([text[c] for c in caps])))
    m = accuracy(pred, np.array(target))
    b = accuracy(baseline_predict(table, groups, overall), np.array(target))
    return {
        "top1": round(m["top1"], 4),
        "within1": round(m["within1"], 4),
        "baseline_top1": round(b["top1"], 4),
        "baseline_within1": round(b["within1"], 4),
        "captions": len(caps),
    }


# ----------------------------------------------------------------------------- the command


def exported_manifest_sha256(model_dir: Path) -> str:
    """sha256 of manifest.json as `amd export` wrote it: without the "evaluation" that record_evaluation adds (an
    evaluation must not change the name of what it evaluated; export writes json.dumps(indent=1) + newline)."""
    manifest = json.loads((model_dir / "manifest.json").read_text())
    manifest.pop("evaluation", None)
    return hashlib.sha256((json.dumps(manifest, indent=1) + "\n").encode()).hexdigest()


@dataclass
class Context:
    """What every evaluation command needs: the exported model, the data, the frozen evaluator, a denoiser."""

    model: ExportedModel
    data: EvalData
    evaluator: Evaluator
    denoise: Any
    all_text: dict[str, np.ndarray]
    embedding_cache: str

    def generator(self, sampling: Sampling | None = None) -> Generator:
        return Generator(self.model, self.denoise, self.embedding_cache, sampling=sampling)

    def text_of(self, prompts: list[str]) -> np.ndarray:
        missing = [p for p in prompts if p not in self.all_text]
        if missing:
            self.all_text.update(self.generator().texts(missing, raw=True))
        return np.stack([self.all_text[p] for p in prompts])


def setup(
    model_dir: str | Path | None,
    backend: str,
    threads: int,
    checkpoint: str | Path | None,
    evaluator_config: str | Path | None,
    data_dir: str | Path | None,
    embedding_cache: str,
    say: Callable[[str], None],
    evaluator_dir: str | Path | None = None,
) -> Context:
    model = load_exported(resolve_model_dir(model_dir))
    overrides: dict[str, Any] = {"embedding_cache": embedding_cache}
    if data_dir:
        overrides["data_dir"] = str(data_dir)
    ecfg = load_evaluator_config(evaluator_config, **overrides)
    data = load_eval_data(resolve_data_dir(ecfg))
    trained_on = model.manifest.get("data", {}).get("prepared_key")
    if trained_on not in (None, data.key):
        say(f"warning: model {model.version} was trained on prepared data {trained_on}, evaluating on {data.key}")
    ev = load_or_train(ecfg, data=data, out=Path(evaluator_dir) if evaluator_dir else None)
    say(f"evaluator {ev.sha256[:16]} ({ev.path}); model {model.version} ({model.path})")

    from ..train import TRAIN_ROOT

    ckpt = Path(checkpoint) if checkpoint else TRAIN_ROOT / str(model.manifest.get("config", {}).get("name", ""))
    denoise = make_denoiser(model, backend, threads, ckpt, say)
    ctx = Context(model, data, ev, denoise, {}, embedding_cache)
    ctx.all_text = ctx.generator().texts(data.captions, raw=True)  # the evaluator's text side: MiniLM's
    return ctx


def evaluate(
    model_dir: str | Path | None = None,
    out: str | Path | None = None,
    protocol: Protocol | None = None,
    backend: str = "auto",
    threads: int = 2,
    checkpoint: str | Path | None = None,
    evaluator_config: str | Path | None = None,
    data_dir: str | Path | None = None,
    embedding_cache: str = "",
    log: Callable[[str], None] | None = None,
    evaluator_dir: str | Path | None = None,
    previous: str | Path | None = None,
) -> dict:
    """Run the whole evaluation; writes metrics.json and metrics.md into `out` and returns the JSON."""
    t_start, cpu_start = time.perf_counter(), time.process_time()
    proto = protocol or Protocol()
    say = log or (lambda s: print(s, flush=True))
    ctx = setup(
        model_dir, backend, threads, checkpoint, evaluator_config, data_dir, embedding_cache, say, evaluator_dir
    )
    model, data, ev, denoise, text_of = ctx.model, ctx.data, ctx.evaluator, ctx.denoise, ctx.text_of
    gen = ctx.generator()
    all_text = ctx.all_text

    test_w = data.split_windows("test")
    cs = load_compound_set(data)
    if len(test_w) < metrics.R_PRECISION_BATCH or len(cs.pairs) < metrics.R_PRECISION_BATCH // 2:
        raise ValueError(f"{data.folder}: {len(test_w)} test windows and {len(cs.pairs)} test compound pairs: too few")
    n_single = min(proto.single_items, len(test_w)) // metrics.R_PRECISION_BATCH * metrics.R_PRECISION_BATCH
    n_comp = min(proto.compound_items, len(cs.pairs))
    max_f = model.shape.max_frames
    # FID references: every real test item of the table
    ref_single = ev.motion([data.window_features(w) for w in test_w.tolist()])["emb"]
    ref_rng = np.random.default_rng([proto.seed, 7])
    ref_items = [compound_item(data, cs, p, ref_rng, max_f) for p in cs.pairs]
    ref_compound = ev.motion(_segments(ref_items, [it.features for it in ref_items])[0])["emb"]

    values: dict[str, dict[str, dict[str, list[float]]]] = {
        "single": {r: {} for r in ROWS_SINGLE},
        "heldout_phrasings": {r: {} for r in ROWS_SINGLE},
        "compound": {r: {} for r in ROWS_COMPOUND},
    }

    def add(table: str, row: str, figs: dict[str, float]) -> None:
        for k, v in figs.items():
            values[table][row].setdefault(k, []).append(float(v))

    for r in range(proto.repeats):
        t_rep = time.perf_counter()
        rng = np.random.default_rng([proto.seed, r])
        windows = np.sort(rng.choice(test_w, n_single, replace=False))
        seen = single_items(data, windows, np.random.default_rng([proto.seed, r, 1]), heldout=False)
        held = single_items(data, windows, np.random.default_rng([proto.seed, r, 2]), heldout=True)
        seeds = rng.integers(0, 2**31, size=(n_single, 1))
        pairs = [cs.pairs[i] for i in np.sort(rng.choice(len(cs.pairs), n_comp, replace=False))]
        comp = [compound_item(data, cs, p, rng, max_f) for p in pairs]
        cseeds = rng.integers(0, 2**31, size=(n_comp, 2))
        mrng = np.random.default_rng([proto.seed, r, 3])

        add("single", "GT", row_metrics(ev, text_of, seen, [it.features for it in seen], ref_single, mrng, None))
        gen_seen = generate_rows(gen, seen, seeds, [None])[None]
        add("single", "AMD", row_metrics(ev, text_of, seen, gen_seen, ref_single, mrng, None))
        add(
            "heldout_phrasings",
            "GT",
            row_metrics(ev, text_of, held, [it.features for it in held], ref_single, mrng, None),
        )
        gen_held = generate_rows(gen, held, seeds, [None])[None]
        add("heldout_phrasings", "AMD", row_metrics(ev, text_of, held, gen_held, ref_single, mrng, None))
        add(
            "compound",
            "GT",
            row_metrics(ev, text_of, comp, [it.features for it in comp], ref_compound, mrng, cs.gt_jerk),
        )
        for mode, feats in generate_rows(gen, comp, cseeds, MODES).items():
            add("compound", str(mode), row_metrics(ev, text_of, comp, feats, ref_compound, mrng, cs.gt_jerk))
        say(
            f"repeat {r + 1}/{proto.repeats}: {time.perf_counter() - t_rep:.0f} s; AMD single R@3 "
            f"{values['single']['AMD']['r_precision_top3'][-1]:.3f} FID {values['single']['AMD']['fid'][-1]:.3f}; "
            f"compound FID AMD {values['compound']['AMD']['fid'][-1]:.3f} J {values['compound']['J']['fid'][-1]:.3f}"
        )

    for r in range(proto.mm_repeats):
        t_rep = time.perf_counter()
        rng = np.random.default_rng([proto.seed, 1000 + r])
        windows = np.sort(rng.choice(test_w, min(proto.mm_prompts, len(test_w)), replace=False))
        seen = single_items(data, windows, np.random.default_rng([proto.seed, 1000 + r, 1]), heldout=False)
        held = single_items(data, windows, np.random.default_rng([proto.seed, 1000 + r, 2]), heldout=True)
        pairs = [
            cs.pairs[i]
            for i in np.sort(rng.choice(len(cs.pairs), min(proto.mm_compound_prompts, len(cs.pairs)), replace=False))
        ]
        comp = [compound_item(data, cs, p, rng, max_f) for p in pairs]
        k = proto.mm_samples
        mrng = np.random.default_rng([proto.seed, 1000 + r, 3])
        # one batch of K samples of every prompt (K seeds each), split back per sample
        for table, items in (("single", seen), ("heldout_phrasings", held)):
            rep = [it for it in items for _ in range(k)]
            seeds = rng.integers(0, 2**31, size=(len(rep), 1))
            feats = generate_rows(gen, rep, seeds, [None])[None]
            per_k = [[feats[i * k + j] for i in range(len(items))] for j in range(k)]
            add(table, "AMD", {"multimodality": multimodality_of(ev, items, per_k, mrng)})
        rep = [it for it in comp for _ in range(k)]
        cseeds = rng.integers(0, 2**31, size=(len(rep), 2))
        for mode, feats in generate_rows(gen, rep, cseeds, MODES).items():
            per_k = [[feats[i * k + j] for i in range(len(comp))] for j in range(k)]
            add("compound", str(mode), {"multimodality": multimodality_of(ev, comp, per_k, mrng)})
        say(f"multimodality repeat {r + 1}/{proto.mm_repeats}: {time.perf_counter() - t_rep:.0f} s")

    result: dict[str, Any] = {
        "model": {
            "version": model.version,
            "manifest_sha256": exported_manifest_sha256(model.path),
            "denoiser_sha256": model.manifest["files"]["denoiser.onnx"]["sha256"],
            "step": model.manifest.get("step"),
            "sampling": asdict(gen.sampling),
        },
        "evaluator": {
            "sha256": ev.sha256,
            "run": ev.path.parent.name,
            "prepared_key": ev.meta.get("prepared_key"),
            "test": ev.meta.get("figures", {}).get("test"),
        },
        "repeats": {
            "metrics": proto.repeats,
            "multimodality": proto.mm_repeats,
            "single_items": n_single,
            "compound_items": n_comp,
            "mm_prompts": min(proto.mm_prompts, len(test_w)),
            "mm_compound_prompts": min(proto.mm_compound_prompts, len(cs.pairs)),
            "mm_samples": proto.mm_samples,
            "seed": proto.seed,
            "dance": proto.dance_repeats,
            "vocabulary_limit": proto.vocabulary_limit,
        },
        "single": summarise(values["single"]),
        "compound": summarise(values["compound"]),
        "heldout_phrasings": summarise(values["heldout_phrasings"]),
        "duration": duration_figures(model, data, all_text),
    }
    if proto.vocabulary_limit and model.manifest.get("vocabulary"):
        from .vocabulary_eval import vocabulary_of

        result["vocabulary"] = vocabulary_of(ctx, proto.vocabulary_limit, proto.seed, say)
    if proto.dance_repeats and has_dance(data):
        from .dance import dance_section

        result["dance"] = dance_section(
            lambda specs: [gen.features(tl) for tl in gen.timelines(specs)],
            features_to_joints,
            lambda feats: ev.motion(feats)["emb"],
            data,
            proto.dance_repeats,
            proto.seed,
            say,
        )
    if previous:
        result["previous"] = compare_to_previous(result, json.loads(Path(previous).read_text()))
    seconds = time.perf_counter() - t_start
    timing = {
        "seconds": round(seconds, 1),
        "cpu_seconds": round(time.process_time() - cpu_start, 1),  # all threads: the wall time of a quiet machine
        "backend": getattr(denoise, "name", "?"),
        "threads": threads,
        "segment_passes": gen.segments,
        "generation_seconds": round(gen.seconds, 1),
    }
    out_dir = Path(out) if out else RESULTS
    out_dir.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=1) + "\n"
    md = render_markdown(result, timing, data, cs)
    (out_dir / "metrics.json").write_text(text)
    (out_dir / "metrics.md").write_text(md)
    record_evaluation(model.path, result)
    say(md)
    say(
        f"amd evaluate: model {model.version}, evaluator {ev.sha256[:16]}, {proto.repeats} repeats "
        f"({proto.mm_repeats} for multimodality) in {seconds / 60:.1f} min ({timing['backend']}, {threads} threads, "
        f"{gen.segments} segment passes) -> {out_dir / 'metrics.json'}, {out_dir / 'metrics.md'}"
    )
    return result


def has_dance(data: EvalData) -> bool:
    from .dance import DANCE

    return any(data.takes[int(ti)]["content"] == DANCE for ti, _, _ in data.windows[data.split_windows("test")])


TEXT_ONLY_TABLES = ("single", "heldout_phrasings", "compound")


def compare_to_previous(result: dict, previous: dict) -> dict[str, Any]:
    """Each text-only figure of the generated rows against another model's: do the 95 % intervals overlap?"""
    figures: dict[str, dict[str, dict[str, Any]]] = {}
    overlap = total = 0
    for table in TEXT_ONLY_TABLES:
        for row, per in result[table].items():
            if row == "GT":
                continue
            for name, v in per.items():
                p = previous.get(table, {}).get(row, {}).get(name)
                if p is None:
                    continue
                ok = abs(v["mean"] - p["mean"]) <= v["ci95"] + p["ci95"]
                figures.setdefault(table, {}).setdefault(row, {})[name] = {"previous": p, "overlap": ok}
                overlap, total = overlap + ok, total + 1
    return {
        "model": previous.get("model", {}).get("version"),
        "overlapping": overlap,
        "of": total,
        "figures": figures,
    }


def record_evaluation(model_dir: Path, result: dict) -> None:
    """The headline figures into the model's manifest.json (issue 3 item 10), written atomically."""

    def pick(table: str, row: str, names: Sequence[str]) -> dict[str, Any]:
        per = result.get(table, {}).get(row, {})
        return {n: per[n] for n in names if n in per}

    summary: dict[str, Any] = {
        "results": "results/metrics.json",
        "evaluator_sha256": result["evaluator"]["sha256"],
        "repeats": result["repeats"]["metrics"],
        "single": {r: pick("single", r, ("fid", "r_precision_top3", "content_acc", "foot_skate")) for r in ROWS_SINGLE},
        "compound": {r: pick("compound", r, ("fid", "peak_jerk", "auj")) for r in ROWS_COMPOUND},
        "heldout_phrasings": pick("heldout_phrasings", "AMD", ("r_precision_top3", "content_acc")),
        "duration": result["duration"],
    }
    if "vocabulary" in result:
        v = result["vocabulary"]
        summary["vocabulary"] = {
            "roc_auc": v["badge"]["calibration"].get("roc_auc_held_out_half"),
            "known_content_acc": v["content_accuracy"]["known"],
        }
    if "dance" in result:
        summary["dance"] = {"bas": result["dance"]["bas"], "fid": result["dance"]["fid"]}
    path = model_dir / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["evaluation"] = summary
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=1) + "\n")
    tmp.replace(path)


# ----------------------------------------------------------------------------- the readable table


def goals(result: dict) -> list[tuple[str, bool | None, str]]:
    """(goal, holds, the figures) for each goal of issue 3."""

    def m(table: str, row: str, name: str) -> float | None:
        v = result[table].get(row, {}).get(name)
        return None if v is None else float(v["mean"])

    out: list[tuple[str, bool | None, str]] = []
    f = {r: m("compound", r, "fid") for r in MODES}
    ok = None if None in f.values() else bool(f["AMD"] < f["F"] < f["I"] < f["J"])  # type: ignore[operator]
    out.append(
        (
            "compound: FID(AMD) < FID(F) < FID(I) < FID(J)",
            ok,
            ", ".join(f"{k} {v:.3f}" for k, v in f.items() if v is not None),
        )
    )
    for name in ("peak_jerk", "auj"):
        a, g = m("compound", "AMD", name), m("compound", "GT", name)
        ok = None if a is None or g is None else bool(a <= 1.5 * g)
        out.append(
            (f"compound: {name} of AMD within 1.5x GT's", ok, f"AMD {a:.4f}, GT {g:.4f}" if ok is not None else "n/a")
        )
    for name in ("r_precision_top3", "content_acc"):
        a, g = m("single", "AMD", name), m("single", "GT", name)
        ok = None if a is None or g is None else bool(a >= 0.9 * g)
        out.append((f"single: {name} of AMD >= 0.9x GT's", ok, f"AMD {a:.3f}, GT {g:.3f}" if ok is not None else "n/a"))
    a, g = m("single", "AMD", "foot_skate"), m("single", "GT", "foot_skate")
    ok = None if a is None or g is None else bool(a <= 1.5 * g)
    out.append(
        ("single: foot skating of AMD <= 1.5x GT's", ok, f"AMD {a:.4f}, GT {g:.4f}" if ok is not None else "n/a")
    )
    a, s = m("heldout_phrasings", "AMD", "content_acc"), m("single", "AMD", "content_acc")
    ok = None if a is None or s is None else bool(a >= 0.9 * s)
    out.append(
        (
            "held-out phrasings lose <= 10% content accuracy (AMD)",
            ok,
            f"held-out {a:.3f}, seen {s:.3f}" if ok is not None else "n/a",
        )
    )
    d = result["duration"]
    out.append(("duration: within +-1 unit beats the median baseline", bool(d["within1"] > d["baseline_within1"]),
                f"E_D {d['within1']:.3f}, baseline {d['baseline_within1']:.3f}"))  # fmt: skip
    return out


def _cell(v: dict | None) -> str:
    if v is None:
        return "–"
    return f"{v['mean']:.3f} ± {v['ci95']:.3f}"


def render_markdown(result: dict, timing: dict, data: EvalData, cs: CompoundSet) -> str:
    rep, mdl, evl = result["repeats"], result["model"], result["evaluator"]
    lines = [
        "# AMD on our corpus: the paper's Table 1 (`amd evaluate`)",
        "",
        f"Model **{mdl['version']}** (manifest sha256 `{mdl['manifest_sha256'][:16]}`, denoiser.onnx sha256 "
        f"`{mdl['denoiser_sha256'][:16]}`, training step {mdl['step']}), sampling {mdl['sampling']}.",
        f"Evaluator sha256 `{evl['sha256'][:16]}` (run {evl['run']}, trained on the real training split of "
        f"prepared data {evl['prepared_key']}, frozen before this run). Prepared data {data.key}.",
        f"Repeats: {rep['metrics']} (multimodality {rep['multimodality']}); per repeat {rep['single_items']} test "
        f"windows (single and held-out rows) and {rep['compound_items']} test compound pairs (x 2 segments); "
        f"multimodality {rep['mm_samples']} samples of each of {rep['mm_prompts']} single prompts and "
        f"{rep['mm_compound_prompts']} compound pairs. Mean ± 95 % interval (1.96 std / sqrt(n)). Diversity over "
        "min(300, N - 1) pairs of the N embeddings of a repeat. "
        f"Compound pairs cut to <= {COMPOUND_PREV_MAX} frames before the seam and <= "
        f"max_frames in total; GT_jerk (AUJ) = {cs.gt_jerk:.6f} m/frame³ (mean per-frame jerk of the real "
        "training takes).",
        f"Run: {timing['seconds'] / 60:.1f} min wall, {timing['cpu_seconds'] / 60:.1f} min of CPU, denoiser backend "
        f"{timing['backend']} ({timing['threads']} threads), "
        f"{timing['segment_passes']} sampler passes in {timing['generation_seconds']:.0f} s.",
        "",
    ]
    lines += [
        f"Regenerate: `amd evaluate --model models/{mdl['version']} --repeats {rep['metrics']} --mm-repeats "
        f"{rep['multimodality']} --single-items {rep['single_items']} --compound-items {rep['compound_items']} "
        f"--mm-prompts {rep['mm_prompts']} --mm-compound-prompts {rep['mm_compound_prompts']} --seed {rep['seed']} "
        f"--dance-repeats {rep.get('dance', 0)} --vocabulary-limit {rep.get('vocabulary_limit', 0)}` "
        "(the evaluator is retrained from amd/eval/evaluator.json when absent: same config, same weights).",
        "",
    ]
    if evl.get("test"):
        t = evl["test"]
        rp = " / ".join(f"{t[f'r_precision_top{k}']:.3f}" for k in (1, 2, 3) if f"r_precision_top{k}" in t) or "n/a"
        lines += [
            f"Evaluator on real test data ({t['items']} windows, one caption each): R-precision top-1/2/3 {rp}, "
            f"MM-Dist {t['mm_dist']:.3f}, content accuracy {t['content_acc']:.3f}, style accuracy "
            f"{t['style_acc']:.3f}.",
            "",
        ]
    names = [
        ("fid", "FID ↓"),
        ("r_precision_top1", "R@1 ↑"),
        ("r_precision_top2", "R@2 ↑"),
        ("r_precision_top3", "R@3 ↑"),
        ("mm_dist", "MM-Dist ↓"),
        ("diversity", "Diversity →"),
        ("multimodality", "MModality ↑"),
        ("content_acc", "Content ↑"),
        ("style_acc", "Style ↑"),
        ("foot_skate", "Skate ↓"),
        ("peak_jerk", "PJ →"),
        ("auj", "AUJ ↓"),
    ]
    for table, title in (
        ("single", "Single segments (test windows)"),
        ("heldout_phrasings", "Single segments, held-out phrasings as prompts"),
        ("compound", "Compound: two prompts joined (test compound pairs)"),
    ):
        rows = result[table]
        cols = [(k, h) for k, h in names if any(k in v for v in rows.values())]
        lines += [f"## {title}", "", "| row | " + " | ".join(h for _, h in cols) + " |"]
        lines.append("|---|" + "---|" * len(cols))
        for row, v in rows.items():
            lines.append(f"| {row} | " + " | ".join(_cell(v.get(k)) for k, _ in cols) + " |")
        lines.append("")
    d = result["duration"]
    lines += [
        "## Duration (E_D, duration.onnx, test captions)",
        "",
        "| | top-1 | within ±1 unit |",
        "|---|---|---|",
        f"| E_D | {d['top1']:.3f} | {d['within1']:.3f} |",
        f"| per-content median of the training takes | {d['baseline_top1']:.3f} | {d['baseline_within1']:.3f} |",
        "",
        "## Goals (issue 3)",
        "",
        "| goal | holds | figures |",
        "|---|---|---|",
    ]
    for goal, ok, figs in goals(result):
        lines.append(f"| {goal} | {'n/a' if ok is None else ('yes' if ok else 'no')} | {figs} |")
    lines.append("")
    if "vocabulary" in result:
        from .vocabulary_eval import render as render_vocabulary

        lines += ["## Vocabulary (issue 8)", "", render_vocabulary(result["vocabulary"]), ""]
    if "dance" in result:
        from .dance import render as render_dance

        lines += [render_dance(result["dance"])]
    if "previous" in result:
        p = result["previous"]
        lines += [
            f"## Text-only figures against the previous model ({p['model']})",
            "",
            f"{p['overlapping']} of {p['of']} generated-row figures have 95 % intervals overlapping the previous "
            "model's; the others:",
            "",
            "| table | row | metric | this | previous |",
            "|---|---|---|---|---|",
        ]
        for table, rows in p["figures"].items():
            for row, per in rows.items():
                for name, f in per.items():
                    if not f["overlap"]:
                        this = result[table][row][name]
                        lines.append(f"| {table} | {row} | {name} | {_cell(this)} | {_cell(f['previous'])} |")
        lines.append("")
    return "\n".join(lines)


def main_evaluate(args: Any) -> int:
    proto = Protocol(
        repeats=args.repeats,
        mm_repeats=args.mm_repeats,
        single_items=args.single_items,
        compound_items=args.compound_items,
        mm_prompts=args.mm_prompts,
        mm_compound_prompts=args.mm_compound_prompts,
        seed=args.seed,
        dance_repeats=args.dance_repeats,
        vocabulary_limit=args.vocabulary_limit,
    )
    evaluate(
        args.model,
        args.out,
        proto,
        backend=args.backend,
        threads=args.threads,
        checkpoint=args.checkpoint,
        evaluator_config=args.evaluator_config,
        data_dir=args.data_dir,
        previous=args.previous,
    )
    return 0


if __name__ == "__main__":
    sys.exit(0)
