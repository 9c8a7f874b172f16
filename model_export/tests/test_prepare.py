"""`amd prepare` on the real corpus (through its cache) and on a small corpus with broken files."""

from __future__ import annotations

import io
import json
import tarfile
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from amd.core.features import features_to_joints
from amd.core.skeleton import FEATURE_SLICES
from amd.data import prepare as prep
from amd.data.corpus import data_dir


@pytest.fixture(scope="module")
def prepared():
    path = prep.prepare(quiet=True)
    return path, *prep.load_prepared(path)


def test_round_trip_within_1mm_on_every_take(prepared):
    _, index, features, joints, _, _ = prepared
    errors = []
    for t in index["takes"]:
        a, b = t["feature_range"]
        ja, jb = t["joint_range"]
        recovered = features_to_joints(features[a:b])
        errors.append(float(np.abs(recovered - joints[ja : jb - 1]).max()))
    errors_mm = np.array(errors) * 1000
    print(
        f"round trip over {len(errors)} takes (mm): max {errors_mm.max():.5f}, p99 {np.percentile(errors_mm, 99):.5f}"
    )
    assert len(errors) > 3000
    assert errors_mm.max() <= 1.0


def test_all_three_corpus_folders_are_converted(prepared):
    _, index, *_ = prepared
    by_source = Counter(t["source"] for t in index["takes"])
    assert by_source["bandai"] > 2900 and by_source["cmu-actions"] > 250 and by_source["cmu-dance"] >= 55


def test_splits_are_by_take_stratified_about_85_10_5(prepared):
    _, index, *_ = prepared
    takes = index["takes"]
    n = Counter(t["split"] for t in takes)
    total = len(takes)
    assert abs(n["train"] / total - 0.85) < 0.02 and abs(n["test"] / total - 0.10) < 0.02
    assert abs(n["val"] / total - 0.05) < 0.02
    groups: dict[tuple[str, str], Counter] = {}
    for t in takes:
        groups.setdefault((t["content"], t["style"]), Counter())[t["split"]] += 1
    for key, c in groups.items():
        if sum(c.values()) >= 40:  # every large content x style cell is represented in test
            assert 0.06 < c["test"] / sum(c.values()) < 0.14, key


def test_split_assignment_is_deterministic():
    takes = [{"id": f"t{i}", "content": "walk" if i % 3 else "run", "style": "neutral"} for i in range(100)]
    again = [dict(t) for t in reversed(takes)]
    prep._split_of(takes)
    prep._split_of(again)
    assert {t["id"]: t["split"] for t in takes} == {t["id"]: t["split"] for t in again}


def test_windows_are_40_to_196_frames_in_units_of_4_inside_their_take(prepared):
    _, index, *_ = prepared
    for ti, start, length in index["windows"]:
        assert 40 <= length <= 196 and length % 4 == 0
        assert 0 <= start and start + length <= index["takes"][ti]["n_frames"]


def test_pairs_are_consecutive_windows_of_one_take(prepared):
    _, index, *_ = prepared
    w = index["windows"]
    assert len(index["pairs"]) > 100
    for prev, cur in index["pairs"]:
        assert w[prev][0] == w[cur][0] and w[prev][1] + w[prev][2] == w[cur][1]


def test_long_takes_yield_several_windows_and_short_gestures_are_held(prepared):
    _, index, *_ = prepared
    salsa = next(t for t in index["takes"] if t["id"] == "cmu-dance/60_01")
    assert len(salsa["windows"]) >= 3
    held = [t for t in index["takes"] if t["padded_frames"]]
    assert held and all(t["content"].startswith(prep.GESTURE_CONTENTS) for t in held)


def test_stats_come_from_the_training_split_with_floored_std(prepared):
    _, index, features, _, stats, _ = prepared
    rows = np.concatenate([np.arange(*t["feature_range"]) for t in index["takes"] if t["split"] == "train"])
    assert np.allclose(stats["mean"], features[rows].astype(np.float64).mean(axis=0), atol=1e-5)
    assert stats["std"].min() > 0
    a, b = FEATURE_SLICES["rot6d"]
    assert stats["std"][a:b].min() >= 0.05 * np.median(features[rows, a:b].std(axis=0)) * 0.999


def test_held_out_phrasings_are_given_to_test_takes_only(prepared):
    _, index, *_ = prepared
    train_caps = {c for t in index["takes"] if t["split"] != "test" for c in t["captions"]}
    test = [t for t in index["takes"] if t["split"] == "test"]
    assert all(t["heldout_captions"] for t in test)
    assert not any(c in train_caps for t in test for c in t["heldout_captions"])
    assert not any("heldout_captions" in t for t in index["takes"] if t["split"] != "test")


def test_skeleton_file_has_median_bone_lengths_of_a_person(prepared):
    *_, skeleton = prepared
    femur = skeleton.bone_lengths[4]
    assert 0.35 < femur < 0.47 and skeleton.fps == 20


def test_second_prepare_is_a_no_op(prepared):
    t = time.time()
    assert prep.prepare(quiet=True) == prepared[0]
    assert time.time() - t < 5


def test_compound_pairs_are_stored_in_the_index_and_compound_npz_and_reported(prepared):
    path, index, features, *_ = prepared
    entry = index["compound_pairs"]
    with np.load(path / "compound.npz") as m:
        cf, cj = m["features"], m["joints"]
    assert cf.dtype == np.float32 and cf.shape[1] == features.shape[1] and cj.shape[1:] == (22, 3)
    assert entry["pairs"][-1]["feature_range"][1] == len(cf) and entry["pairs"][-1]["joint_range"][1] == len(cj)
    for p in entry["pairs"]:
        fa, fb = p["feature_range"]
        ja, jb = p["joint_range"]
        assert fb - fa == p["prev_len"] + p["cur_len"] and jb - ja == fb - fa + 1
    report = json.loads((path / "report.json").read_text())["compound_pairs"]
    for split in ("train", "test"):
        s = report["splits"][split]
        assert s["pairs"] == sum(p["split"] == split for p in entry["pairs"]) > 0
        assert 0 < s["content_pairs_covered"] <= s["content_pairs_searched"] <= s["content_pairs"]
        assert s["unsupported"] == entry["unsupported"][split]
        assert s["peak_jerk"]["100"] <= report["jerk_threshold"]
    assert report["seconds"] < 120  # of prepare's 3 minutes


# ---------------------------------------------------------------- a small corpus with broken files


def _members(archive: Path, wanted) -> dict[str, bytes]:
    out = {}
    with tarfile.open(archive, "r:xz") as tf:
        for m in tf:
            base = Path(m.name).name
            if m.isfile() and wanted(base, out):
                f = tf.extractfile(m)
                assert f is not None
                out[base] = f.read()
    return out


def _write_tar(path: Path, files: dict[str, bytes]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(path, "w:xz") as tf:
        for name, data in files.items():
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))


@pytest.fixture(scope="module")
def small_corpus(tmp_path_factory):
    real = data_dir()
    root = tmp_path_factory.mktemp("corpus")
    bvh = _members(real / "bandai-namco" / "dataset-1.tar.xz", lambda b, got: b.endswith(".bvh") and len(got) < 2)
    good_a, good_b = sorted(bvh)
    text = bvh[good_a].decode()
    header, motion = text.split("MOTION", 1)
    lines = motion.strip().split("\n")
    broken = {
        "dataset-1_bow_normal_900.bvh": text[: len(text) // 2],  # truncated
        "dataset-1_bye_normal_901.bvh": header
        + "MOTION\n"
        + "\n".join(lines[:3] + [lines[3].replace("0", "nan", 1)] + lines[4:]),
        "dataset-1_guide_normal_902.bvh": header + "MOTION\nFrames: 0\nFrame Time: 0.0333333\n",
        "dataset-1_call_normal_903.bvh": text.replace("Hips", "Pelvis").replace("UpperLeg", "Thigh"),
        "no-label-here.bvh": text,
    }
    files = {f"d1/data/{k}": v for k, v in bvh.items()} | {f"d1/data/{k}": v.encode() for k, v in broken.items()}
    _write_tar(root / "bandai-namco" / "dataset-1.tar.xz", files)
    _write_tar(root / "bandai-namco" / "dataset-2.tar.xz", {"d2/data/dataset-2_walk_normal_001.bvh": bvh[good_b]})
    dance = _members(real / "cmu-dance" / "asf-amc.tar.xz", lambda b, got: b in ("05.asf", "05_03.amc"))
    _write_tar(root / "cmu-dance" / "asf-amc.tar.xz", {f"asf-amc/{k}": v for k, v in dance.items()})
    for arch in ("cgspeed-bvh", "max-bvh"):
        (root / "cmu-dance").mkdir(parents=True, exist_ok=True)
        (root / "cmu-dance" / f"{arch}.tar.xz").write_bytes((real / "cmu-dance" / f"{arch}.tar.xz").read_bytes())
    # cmu-actions: subject 05's skeleton under another subject's name, one take, one AMC without its ASF
    _write_tar(
        root / "cmu-actions" / "asf-amc.tar.xz",
        {"amc/02.asf": dance["05.asf"], "amc/02_01.amc": dance["05_03.amc"], "amc/77_01.amc": dance["05_03.amc"]},
    )
    (root / "cmu-actions" / "takes.csv").write_bytes((real / "cmu-actions" / "takes.csv").read_bytes())
    return root


def test_broken_files_are_reported_by_name_and_the_others_converted(small_corpus, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(prep, "CACHE_ROOT", tmp_path / "cache")
    out = prep.prepare(small_corpus, workers=1)
    report = json.loads((out / "report.json").read_text())
    reasons = {s["take"]: s["reason"] for s in report["skipped"]}
    assert "dataset-1_bow_normal_900.bvh: " in reasons["dataset-1_bow_normal_900.bvh"]
    assert "nan" in reasons["dataset-1_bye_normal_901.bvh"].lower() or "NaN" in reasons["dataset-1_bye_normal_901.bvh"]
    assert "frame" in reasons["dataset-1_guide_normal_902.bvh"].lower()
    assert "pelvis" in reasons["dataset-1_call_normal_903.bvh"] or "l_hip" in reasons["dataset-1_call_normal_903.bvh"]
    assert "no label" in reasons["no-label-here.bvh"]
    assert "ASF" in reasons["77_01.amc"]
    assert "same capture as 05_03.amc" in reasons["05_03.bvh"]
    used = {t["file"] for t in json.loads((out / "index.json").read_text())["takes"]}
    assert {"05_03.amc", "02_01.amc", "131_01.bvh"} <= used
    assert "skipped" in capsys.readouterr().out
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [out.name]


def test_a_small_corpus_still_gets_a_compound_index(small_corpus, tmp_path, monkeypatch):
    monkeypatch.setattr(prep, "CACHE_ROOT", tmp_path / "cache")
    out = prep.prepare(small_corpus, workers=1, quiet=True)
    entry = json.loads((out / "index.json").read_text())["compound_pairs"]
    takes = json.loads((out / "index.json").read_text())["takes"]
    with np.load(out / "compound.npz") as m:
        assert len(m["features"]) == sum(p["prev_len"] + p["cur_len"] for p in entry["pairs"])
    for p in entry["pairs"]:
        assert takes[p["a"]]["split"] == takes[p["b"]]["split"] == p["split"]
    assert "compound_pairs" in json.loads((out / "report.json").read_text())


def test_a_crash_while_writing_leaves_nothing_in_the_cache(small_corpus, tmp_path, monkeypatch):
    monkeypatch.setattr(prep, "CACHE_ROOT", tmp_path / "cache")

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(prep.np, "savez", fail)
    with pytest.raises(OSError, match="disk full"):
        prep.prepare(small_corpus, workers=1, quiet=True)
    assert list((tmp_path / "cache").iterdir()) == []


def test_missing_corpus_says_where_it_looked(tmp_path):
    with pytest.raises(FileNotFoundError, match="AMD_DATA_DIR"):
        prep.prepare(tmp_path / "nowhere", quiet=True)
