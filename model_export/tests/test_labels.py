"""Labels and captions: the CMU-actions table, Bandai file names, CMU dance, held-out phrasings."""

from __future__ import annotations

import csv
import re
import tarfile
import unicodedata
from collections import Counter
from pathlib import Path

import pytest
from amd.data import labels
from amd.data.corpus import data_dir

DATA = data_dir()
TAKES_CSV = DATA / "cmu-actions" / "takes.csv"
BANDAI = {1: DATA / "bandai-namco" / "dataset-1.tar.xz", 2: DATA / "bandai-namco" / "dataset-2.tar.xz"}
PRONOUNS = [labels.Subject("x"), labels.Subject("x", "his", "him"), labels.Subject("x", "her", "her")]


def _need(path: Path) -> Path:
    assert path.exists(), f"corpus file not present: {path} (set AMD_DATA_DIR)"
    return path


def _takes_csv() -> list[dict[str, str]]:
    with _need(TAKES_CSV).open(newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _synthetic_bandai_names() -> list[str]:
    """One file name per (content, style) of each dataset's cfg lists (what the archives may hold)."""
    return [
        f"dataset-{d}_{c}_{s}_001.bvh"
        for d in (1, 2)
        for c in labels.BANDAI_CONTENTS[d]
        for s in labels.BANDAI_STYLES[d]
    ]


def _every_label() -> list[labels.TakeLabel]:
    return labels.all_labels(_synthetic_bandai_names())


def _distinct_by_captions(labs: list[labels.TakeLabel]) -> list[labels.TakeLabel]:
    seen: dict[tuple[str, str, tuple[str, ...]], labels.TakeLabel] = {}
    for lab in labs:
        seen.setdefault((lab.content, lab.style, lab.base_captions), lab)
    return list(seen.values())


@pytest.fixture(scope="module")
def bandai_archives() -> dict[int, tuple[list[str], list[str], list[str]]]:
    """dataset -> (BVH file names, cfg content lines, cfg style lines), streamed from the tar archives."""
    out: dict[int, tuple[list[str], list[str], list[str]]] = {}
    for dataset, path in BANDAI.items():
        names: list[str] = []
        cfg: dict[str, list[str]] = {}
        with tarfile.open(_need(path), "r|xz") as tar:
            for member in tar:
                base = member.name.rsplit("/", 1)[-1]
                if base.endswith(".bvh"):
                    names.append(base)
                elif base in ("content_label.txt", "style_label.txt") and member.isfile():
                    f = tar.extractfile(member)
                    assert f is not None
                    cfg[base] = [ln.strip() for ln in f.read().decode("utf-8").splitlines() if ln.strip()]
        out[dataset] = (names, cfg["content_label.txt"], cfg["style_label.txt"])
    return out


# --- CMU actions table -----------------------------------------------------------------------------------


def test_label_table_has_exactly_one_row_per_takes_csv_row_in_the_same_order():
    rows = _takes_csv()
    table = labels.load_cmu_action_labels()
    assert len(rows) == 334
    assert list(table) == [r["take"] for r in rows]
    assert all(lab.source == "cmu-actions" and len(lab.base_captions) == 1 for lab in table.values())


def test_calibration_kind_and_calibration_content_mark_the_same_four_takes():
    rows = _takes_csv()
    table = labels.load_cmu_action_labels()
    by_kind = {r["take"] for r in rows if r["kind"] == "calibration"}
    by_content = {t for t, lab in table.items() if lab.content == labels.CALIBRATION}
    assert by_kind == by_content == {"105_06", "127_01", "127_02", "135_08"}


def test_calibration_take_returns_none_and_has_no_captions():
    assert labels.label_cmu_action("105_06") is None
    assert labels.label_cmu_action("127_02.amc") is None
    with pytest.raises(ValueError, match="calibration"):
        labels.captions_for(labels.load_cmu_action_labels()["135_08"], "train", 0, 3)


def test_unknown_cmu_take_raises_key_error():
    with pytest.raises(KeyError, match="99_99"):
        labels.label_cmu_action("99_99")
    with pytest.raises(KeyError, match="02_01"):
        labels.label_cmu_dance("02_01")


def test_cmu_descriptions_map_to_the_expected_content_and_style():
    expected = {
        "105_13": ("walk", "sad"),  # SadWalk
        "105_14": ("walk", "sad"),  # DepressedWalk (merged with sad)
        "105_33": ("walk", "masculine"),  # MachoWalk (merged with Bandai masculinity)
        "105_20": ("walk", "not-confident"),  # ShyWalk (merged with Bandai not-confident)
        "105_16": ("walk", "limp"),
        "105_19": ("walk", "march"),
        "17_03": ("walk", "sneaky"),  # walk stealthily
        "16_17": ("walk-turn-left", "neutral"),
        "16_30": ("walk-turn-right", "neutral"),
        "16_11": ("walk-left", "neutral"),  # walk, veer left
        "16_51": ("run-turn-left", "neutral"),
        "127_19": ("run-stop", "neutral"),
        "105_53": ("jump-turn", "neutral"),  # "180"
        "118_01": ("jump", "neutral"),
        "64_01": ("golf-swing", "neutral"),  # "Swing", subject 64 is golf
        "135_07": ("kick", "neutral"),  # mawashi geri
        "135_09": ("punch", "neutral"),  # oi zuki
        "135_06": ("karate", "neutral"),  # heian shodan kata
        "02_07": ("slash", "neutral"),  # swordplay, merged with Bandai slash
        "29_16": ("animal", "neutral"),
        "55_02": ("dance", "lambada"),
        "93_06": ("dance", "lindy-hop"),
        "14_27": ("sit-stand", "neutral"),
        "14_33": ("climb", "neutral"),
    }
    for take, (content, style) in expected.items():
        lab = labels.label_cmu_action(take)
        assert lab is not None, take
        assert (lab.content, lab.style) == (content, style), take
    roundhouse = labels.label_cmu_action("135_07")
    assert roundhouse is not None and roundhouse.base_captions == ("someone does a roundhouse kick",)


def test_cmu_action_vocabulary_is_reasonably_small_and_every_label_is_in_the_vocabularies():
    table = labels.load_cmu_action_labels()
    contents = {lab.content for lab in table.values()} - {labels.CALIBRATION}
    assert 30 <= len(contents) <= 45
    assert contents <= set(labels.content_vocabulary())
    assert {lab.style for lab in table.values()} <= set(labels.style_vocabulary())


# --- Bandai ----------------------------------------------------------------------------------------------


def test_bandai_file_name_gives_content_and_merged_style():
    lab = labels.label_bandai("dataset-2_walk-turn-left_elderly_012.bvh")
    assert lab == labels.TakeLabel("bandai", "dataset-2_walk-turn-left_elderly_012", "walk-turn-left", "elderly", ())
    assert labels.label_bandai("data/dataset-1_walk_old_002.bvh").style == "elderly"
    assert labels.label_bandai("dataset-2_run_exhausted_001.bvh").style == "tired"
    assert labels.label_bandai("dataset-1_bow_tired_001.bvh").style == "tired"
    assert labels.label_bandai("dataset-1_walk_masculinity_001.bvh").style == "masculine"
    assert labels.label_bandai("dataset-2_walk_masculine_001.bvh").style == "masculine"
    assert labels.label_bandai("dataset-1_bye_normal_001.bvh").style == "neutral"
    assert labels.label_bandai("dataset-1_dance-short_normal_001.bvh").content == "dance"
    assert labels.label_bandai("dataset-1_walk_not-confident_001.bvh").style == "not-confident"


@pytest.mark.parametrize(
    "name",
    [
        "dataset-3_walk_normal_001.bvh",
        "dataset-2_walk_normal.bvh",
        "dataset-2_walk_normal_001.json",
        "dataset-2_fly_normal_001.bvh",
        "dataset-2_walk_old_001.bvh",  # "old" is a dataset-1 style
        "walk_normal_001.bvh",
        "",
    ],
)
def test_unparsable_bandai_name_raises_value_error_naming_the_file(name):
    with pytest.raises(ValueError, match=re.escape(repr(name))):
        labels.label_bandai(name)


def test_every_bandai_file_in_both_archives_labels_into_the_vocabularies(bandai_archives):
    total = 0
    content_vocab, style_vocab = set(labels.content_vocabulary()), set(labels.style_vocabulary())
    for dataset, (names, cfg_contents, cfg_styles) in bandai_archives.items():
        assert cfg_contents == [f"dataset-{dataset}_{c}" for c in labels.BANDAI_CONTENTS[dataset]]
        assert cfg_styles == [f"dataset-{dataset}_{s}" for s in labels.BANDAI_STYLES[dataset]]
        for name in names:
            lab = labels.label_bandai(name)
            assert lab.source == "bandai" and lab.take == name.removesuffix(".bvh")
            assert lab.content in content_vocab and lab.style in style_vocab, name
            assert lab.base_captions == ()
        total += len(names)
    assert len(bandai_archives[1][0]) == 174
    assert len(bandai_archives[2][0]) == 2902
    assert total == 3076


def test_every_bandai_cfg_content_and_style_maps_into_the_vocabularies():
    for name in _synthetic_bandai_names():
        lab = labels.label_bandai(name)
        assert lab.content in labels.content_vocabulary(), name
        assert lab.style in labels.style_vocabulary(), name
    merged = Counter(labels.label_bandai(n).style for n in _synthetic_bandai_names())
    assert merged["elderly"] == 17 + 10  # dataset-1 "old" and dataset-2 "elderly" are one style
    assert "old" not in labels.style_vocabulary() and "exhausted" not in labels.style_vocabulary()


# --- CMU dance -------------------------------------------------------------------------------------------


def test_cmu_dance_takes_have_their_dance_as_style():
    dance = [labels.label_cmu_dance(t) for t in labels.CMU_DANCE_TAKES]
    styles = Counter(lab.style for lab in dance if lab.content == "dance")
    assert styles == {"modern": 19, "salsa": 30, "russian": 2, "macarena": 1, "chicken-dance": 1, "animal-dance": 3}
    assert (
        labels.label_cmu_dance("05_03.amc").base_captions[0].endswith(": sideways arabesque, turn step, folding arms")
    )
    assert labels.label_cmu_dance("60_01").base_captions[0] == "a man dances salsa with a partner"
    assert labels.label_cmu_dance("61_15").base_captions[0] == "a woman dances salsa with a partner"
    assert labels.label_cmu_dance("143_35").base_captions == ("a person dances the Macarena",)
    assert labels.label_cmu_dance("55_27").base_captions == ("a person dances like an ant",)


def test_max_bvh_takes_are_a_michael_jackson_walk_and_hop_not_dance():
    walk, walk2, hop = (labels.label_cmu_dance(f"131_0{i}.bvh") for i in (1, 2, 3))
    assert (walk.content, walk2.content, hop.content) == ("walk", "walk", "hop")
    assert {walk.style, walk2.style, hop.style} == {"michael-jackson"}
    assert "hops" in hop.base_captions[0]


def test_cmu_dance_labels_cover_the_archives_takes():
    folder = _need(DATA / "cmu-dance")
    found: set[str] = set()
    for archive, ext in (("asf-amc.tar.xz", ".amc"), ("max-bvh.tar.xz", ".bvh")):
        with tarfile.open(_need(folder / archive), "r|xz") as tar:
            found |= {m.name.rsplit("/", 1)[-1].removesuffix(ext) for m in tar if m.name.endswith(ext)}
    assert found == set(labels.CMU_DANCE_TAKES)
    assert len(found) == 59


# --- phrasings and captions ------------------------------------------------------------------------------


def test_every_content_has_at_least_four_train_and_one_heldout_phrasing():
    for content in labels.content_vocabulary():
        phrases = labels.content_phrasings(content)
        assert len(set(phrases.train)) >= 4, content
        assert len(set(phrases.heldout)) >= 1, content
        assert not set(phrases.train) & set(phrases.heldout), content


def test_every_style_but_neutral_has_train_and_heldout_phrasings():
    for style in labels.style_vocabulary():
        if style == labels.NEUTRAL:
            continue
        phrases = labels.style_phrasings(style)
        assert len(set(phrases.train)) >= 4, style
        assert len(set(phrases.heldout)) >= 1, style
        assert not set(phrases.train) & set(phrases.heldout), style


def test_no_heldout_phrasing_appears_in_any_train_caption():
    labs = _distinct_by_captions(_every_label())
    train = {c for lab in labs for c in labels.caption_pool(lab)}
    heldout = {c for lab in labs for c in labels.caption_pool(lab, heldout=True)}
    assert train and heldout
    assert not train & heldout
    fragments = {p for c in labels.content_vocabulary() for p in labels.content_phrasings(c).heldout}
    fragments |= {p for s in labels.style_vocabulary() if s != "neutral" for p in labels.style_phrasings(s).heldout}
    text = "\n".join(sorted(train))
    for fragment in sorted(fragments):
        for subject in PRONOUNS:
            filled = fragment.replace("{their}", subject.their).replace("{them}", subject.them)
            if filled in text:  # a plain substring test first; the word-boundary search only on a hit
                assert re.search(rf"(?<![\w-]){re.escape(filled)}(?![\w-])", text) is None, filled


def test_heldout_captions_come_only_from_heldout_phrasings_of_the_take():
    for lab in _distinct_by_captions(_every_label()):
        heldout = labels.captions_for(lab, "heldout", 3, 5)
        assert heldout, lab.take
        assert not set(heldout) & set(labels.caption_pool(lab)), lab.take
        for split in ("train", "val", "test"):
            assert set(labels.captions_for(lab, split, 3, 5)) <= set(labels.caption_pool(lab)), lab.take


def test_captions_are_deterministic_distinct_and_vary_across_seeds():
    cases = [
        labels.label_bandai("dataset-2_walk-turn-left_elderly_012.bvh"),
        labels.label_bandai("dataset-1_bye_normal_001.bvh"),
        labels.label_cmu_action("105_13"),
        labels.label_cmu_dance("60_04"),
    ]
    for lab in cases:
        assert lab is not None
        for split in labels.SPLITS:
            first = labels.captions_for(lab, split, 7, 4)
            assert first == labels.captions_for(lab, split, 7, 4)
            assert len(first) == 4 == len(set(first))
            across = {tuple(labels.captions_for(lab, split, seed, 4)) for seed in range(8)}
            assert len(across) > 1, (lab.take, split)
        assert labels.captions_for(lab, "train", 7, 4) != labels.captions_for(lab, "val", 7, 4)


def test_captions_do_not_depend_on_global_random_state():
    import random

    lab = labels.label_bandai("dataset-2_run_active_003.bvh")
    random.seed(1)
    a = labels.captions_for(lab, "train", 0, 5)
    random.seed(2)
    random.random()
    assert labels.captions_for(lab, "train", 0, 5) == a


def test_base_caption_is_a_frequent_train_caption_and_never_heldout():
    lab = labels.label_cmu_action("29_16")
    assert lab is not None and lab.base_captions == ("a person acts like a bear",)
    hits = sum("a person acts like a bear" in labels.captions_for(lab, "train", seed, 1) for seed in range(200))
    assert 50 <= hits <= 150  # the base captions weigh as much as all template captions together
    assert all("a person acts like a bear" not in labels.captions_for(lab, "heldout", s, 10) for s in range(20))


def test_small_pool_returns_every_caption_once():
    lab = labels.label_bandai("dataset-1_bye_normal_001.bvh")
    pool = labels.caption_pool(lab, heldout=True)
    got = labels.captions_for(lab, "heldout", 0, 1000)
    assert sorted(got) == sorted(pool)


def test_captions_for_rejects_unknown_split_and_nonpositive_n():
    lab = labels.label_bandai("dataset-2_walk_normal_001.bvh")
    with pytest.raises(ValueError, match="split"):
        labels.captions_for(lab, "training", 0, 1)
    with pytest.raises(ValueError, match="n must be"):
        labels.captions_for(lab, "train", 0, 0)


def test_styled_captions_carry_style_words_and_neutral_ones_do_not():
    old = labels.caption_pool(labels.label_bandai("dataset-2_walk-turn-left_elderly_012.bvh"))
    assert "an elderly person walks and turns left" in old
    assert "an old man walks forward, then turns to his left" in old
    assert "slowly, like an old person, someone walks and turns left" in old
    assert all(re.search(r"old|elderly", c) for c in old)
    plain = labels.caption_pool(labels.label_bandai("dataset-2_walk-turn-left_normal_001.bvh"))
    assert "a person walks and turns left" in plain and "walks and turns left" in plain
    assert not any(re.search(r"old|elderly|slowly", c) for c in plain)


def test_captions_read_like_english():
    words = re.compile(r"^[a-z][A-Za-z0-9 ,.'/:-]*[A-Za-z0-9]$")
    for lab in _distinct_by_captions(_every_label()):
        for caption in labels.caption_pool(lab) + labels.caption_pool(lab, heldout=True):
            assert 1 <= len(caption) <= 200, caption
            assert not any(unicodedata.category(ch).startswith("C") for ch in caption), caption
            assert "_" not in caption and "  " not in caption and "{" not in caption, caption
            assert " ," not in caption and ",," not in caption, caption
            assert words.match(caption), caption
            tokens = caption.lower().replace(",", " ").split()
            assert all(a != b for a, b in zip(tokens, tokens[1:], strict=False)), caption


def test_vocabularies_are_sorted_and_exclude_calibration():
    contents, styles = labels.content_vocabulary(), labels.style_vocabulary()
    assert contents == sorted(contents) and styles == sorted(styles)
    assert "calibration" not in contents and "neutral" in styles
    for lab in _every_label():
        assert lab.content in contents and lab.style in styles, lab.take
