"""Content and style labels for every take, and the captions a person would type for them.

Three sources share one action vocabulary (DESIGN.md §3, "Corpus" and "Captions a person would type"):

* Bandai-Namco datasets 1 and 2: content and style come from the file name
  (``dataset-2_walk-turn-left_elderly_012.bvh``); synonymous styles of the two datasets are merged
  (old = elderly, tired = exhausted, masculinity = masculine).
* CMU actions: the committed, hand-written ``cmu_actions_labels.csv`` maps every row of the corpus'
  ``takes.csv`` to a content, a style and one take-specific caption; calibration takes have content
  ``calibration`` and are excluded (``label_cmu_action`` returns None for them).
* CMU dance: the 56 dance AMC takes (content ``dance``, style = the dance) and the three 3ds-Max BVH
  takes of subject 131 (a Michael-Jackson-style walk and hop, not dance).

Captions are built from phrasings: several verb phrases per content ("walks and turns left") and several
subject and manner phrases per style ("an elderly person", "slowly, like an old person"), combined by
templates. Some phrasings of every content and every style are held out: they appear only in captions of
the ``heldout`` split, never in ``train``/``val``/``test`` captions. Pure Python, no numpy.
"""

from __future__ import annotations

import csv
import io
import math
import random
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache, lru_cache
from importlib import resources

SOURCES: tuple[str, ...] = ("bandai", "cmu-actions", "cmu-dance")
SPLITS: tuple[str, ...] = ("train", "val", "test", "heldout")
NEUTRAL = "neutral"
CALIBRATION = "calibration"
DANCE = "dance"
CMU_ACTIONS_CSV = "cmu_actions_labels.csv"


@dataclass(frozen=True)
class TakeLabel:
    """What a take shows. ``base_captions`` are the take-specific sentences (empty for Bandai)."""

    source: str
    take: str
    content: str
    style: str
    base_captions: tuple[str, ...] = ()


@dataclass(frozen=True)
class Phrases:
    """Phrasings of one label: those captions may use for train/val/test, and those held out."""

    train: tuple[str, ...]
    heldout: tuple[str, ...]


@dataclass(frozen=True)
class Subject:
    """A grammatical subject with its pronouns (for ``{their}`` and ``{them}`` in phrasings)."""

    text: str
    their: str = "their"
    them: str = "them"


@dataclass(frozen=True)
class StylePhrases:
    """A manner style: subjects that carry it ("an old man") and manner adverbials ("slowly, like …")."""

    subjects: tuple[Subject, ...]
    manners: tuple[str, ...]
    heldout_subjects: tuple[Subject, ...]
    heldout_manners: tuple[str, ...]


def _man(text: str) -> Subject:
    return Subject(text, "his", "him")


def _woman(text: str) -> Subject:
    return Subject(text, "her", "her")


def _s(*texts: str) -> tuple[Subject, ...]:
    return tuple(Subject(t) for t in texts)


def _p(train: Iterable[str], heldout: Iterable[str]) -> Phrases:
    return Phrases(tuple(train), tuple(heldout))


# Subjects of captions whose style adds no subject of its own. Gender is not known for the corpus' actors.
NEUTRAL_SUBJECTS: tuple[Subject, ...] = _s("a person", "someone", "the person")

# Verb phrases per content: third person singular, no subject; {their}/{them} follow the subject.
CONTENT_PHRASES: dict[str, Phrases] = {
    # --- locomotion (Bandai names) ---
    "walk": _p(
        ["walks forward", "walks", "walks straight ahead", "takes a walk", "walks along", "strolls forward"],
        ["goes for a short walk", "moves ahead on foot"],
    ),
    "walk-back": _p(
        ["walks backward", "walks backwards", "steps backward", "walks in reverse", "backs up step by step"],
        ["retreats by walking backward", "steps back without turning around"],
    ),
    "walk-left": _p(
        [
            "walks to the left",
            "walks diagonally to the left",
            "walks forward and to the left",
            "veers left while walking",
            "walks off toward the left",
        ],
        ["heads left on foot", "walks leftward"],
    ),
    "walk-right": _p(
        [
            "walks to the right",
            "walks diagonally to the right",
            "walks forward and to the right",
            "veers right while walking",
            "walks off toward the right",
        ],
        ["heads right on foot", "walks rightward"],
    ),
    "walk-turn-left": _p(
        [
            "walks and turns left",
            "walks forward, then turns to {their} left",
            "walks and makes a left turn",
            "turns left while walking",
            "walks ahead and turns to the left",
        ],
        ["walks, then swings around to the left", "takes a left turn on foot"],
    ),
    "walk-turn-right": _p(
        [
            "walks and turns right",
            "walks forward, then turns to {their} right",
            "walks and makes a right turn",
            "turns right while walking",
            "walks ahead and turns to the right",
        ],
        ["walks, then swings around to the right", "takes a right turn on foot"],
    ),
    "run": _p(
        ["runs forward", "runs", "jogs forward", "runs straight ahead", "runs at a steady pace"],
        ["goes for a run", "hurries forward at a run"],
    ),
    "dash": _p(
        [
            "dashes forward",
            "sprints forward",
            "runs as fast as possible",
            "sprints at full speed",
            "dashes ahead at top speed",
        ],
        ["bolts forward", "races ahead at full tilt"],
    ),
    # --- gestures (Bandai names) ---
    "bow": _p(
        ["bows", "bows politely", "takes a bow", "bends forward in a bow", "bows {their} head and upper body"],
        ["gives a respectful bow", "bends at the waist in greeting"],
    ),
    "bye": _p(
        ["waves goodbye", "waves goodbye with one hand", "says goodbye with a wave", "raises a hand and waves goodbye"],
        ["waves farewell", "gives a little goodbye wave"],
    ),
    "byebye": _p(
        [
            "waves goodbye with both hands",
            "waves bye-bye with both arms",
            "says goodbye, waving both hands",
            "waves both hands to say goodbye",
        ],
        ["bids farewell with both hands waving", "gives a big two-handed goodbye wave"],
    ),
    "guide": _p(
        [
            "gestures the way with {their} hand",
            "shows the way",
            "guides a guest with an open hand",
            "points the way with an arm",
            "motions toward a direction with one hand",
        ],
        ["directs a visitor with a sweep of the hand", "indicates where to go with a hand gesture"],
    ),
    "respond": _p(
        [
            "raises a hand to respond",
            "puts a hand up to answer",
            "responds by raising one hand",
            "lifts a hand in reply",
        ],
        ["raises a hand as if answering a question", "signals a reply with one raised hand"],
    ),
    "call": _p(
        [
            "calls out to a friend",
            "calls a friend over",
            "shouts to get attention",
            "calls out with {their} hands near the mouth",
        ],
        ["hollers to a friend far away", "beckons a friend by calling out"],
    ),
    "raise-up-left-hand": _p(
        [
            "raises {their} left hand",
            "lifts {their} left hand up",
            "puts {their} left hand up",
            "raises the left arm",
            "holds up {their} left hand",
        ],
        ["sticks {their} left hand up in the air", "lifts the left arm above the head"],
    ),
    "raise-up-right-hand": _p(
        [
            "raises {their} right hand",
            "lifts {their} right hand up",
            "puts {their} right hand up",
            "raises the right arm",
            "holds up {their} right hand",
        ],
        ["sticks {their} right hand up in the air", "lifts the right arm above the head"],
    ),
    "raise-up-both-hands": _p(
        [
            "raises both hands",
            "lifts both arms up",
            "puts both hands up",
            "raises both arms overhead",
            "throws both hands up",
        ],
        ["lifts both hands into the air", "holds both arms up high"],
    ),
    "wave-left-hand": _p(
        [
            "waves {their} left hand",
            "waves with the left hand",
            "waves hello with {their} left hand",
            "raises the left hand and waves",
        ],
        ["gives a wave with the left hand", "waves the left hand from side to side"],
    ),
    "wave-right-hand": _p(
        [
            "waves {their} right hand",
            "waves with the right hand",
            "waves hello with {their} right hand",
            "raises the right hand and waves",
        ],
        ["gives a wave with the right hand", "waves the right hand from side to side"],
    ),
    "wave-both-hands": _p(
        ["waves both hands", "waves with both hands", "waves both arms overhead", "waves hello with both hands"],
        ["gives a two-handed wave", "waves both arms from side to side"],
    ),
    "punch": _p(
        ["punches", "throws a punch", "throws punches", "punches forward", "strikes with {their} fists"],
        ["jabs and hooks with the fists", "lands a few punches in the air"],
    ),
    "kick": _p(
        ["kicks", "does a kick", "kicks out with one leg", "throws a kick", "kicks high"],
        ["lashes out with a foot", "delivers a strong kick"],
    ),
    "slash": _p(
        [
            "slashes with a sword",
            "swings a sword",
            "slashes at the air with a blade",
            "cuts with a sword",
            "fights with a sword",
        ],
        ["hacks and slices with an imaginary blade", "wields a sword and strikes"],
    ),
    DANCE: _p(
        ["dances", "dances freely", "dances to music", "does a dance", "performs a dance"],
        ["busts some dance moves", "moves rhythmically to a beat"],
    ),
    # --- CMU-only actions ---
    "run-turn-left": _p(
        [
            "runs and turns left",
            "runs, then turns to the left",
            "jogs and curves to the left",
            "runs forward and makes a left turn",
            "turns left while running",
        ],
        ["cuts left while running", "runs and swerves to the left"],
    ),
    "run-turn-right": _p(
        [
            "runs and turns right",
            "runs, then turns to the right",
            "jogs and curves to the right",
            "runs forward and makes a right turn",
            "turns right while running",
        ],
        ["cuts right while running", "runs and swerves to the right"],
    ),
    "run-stop": _p(
        [
            "runs and stops suddenly",
            "runs, then comes to a quick stop",
            "jogs and stops abruptly",
            "runs forward and halts",
            "stops short while running",
        ],
        ["sprints and then brakes hard", "runs and pulls up to a sudden halt"],
    ),
    "run-jump": _p(
        [
            "runs and jumps over something",
            "takes a running leap",
            "runs and leaps forward",
            "runs up and jumps over an obstacle",
            "jumps while running",
        ],
        ["hurdles over something mid-run", "bounds over an obstacle on the run"],
    ),
    "jump": _p(
        ["jumps", "jumps forward", "jumps up", "does a jump", "jumps with both feet"],
        ["springs into the air", "takes a leap from standing"],
    ),
    "jump-turn": _p(
        [
            "jumps and turns in the air",
            "jumps and spins around",
            "does a jump turn",
            "turns around in mid-air while jumping",
            "jumps and rotates",
        ],
        ["spins around mid-jump", "leaps up and twists around"],
    ),
    "hop": _p(
        ["hops", "hops on one foot", "hops up and down", "does small hops", "hops in place"],
        ["bounces on one leg", "bounces up and down on the spot"],
    ),
    "duck": _p(
        [
            "ducks under something",
            "crouches down to duck under an obstacle",
            "runs and ducks underneath something",
            "ducks low",
            "bends down to pass under something",
        ],
        ["stoops to get under a barrier", "dips low beneath an obstacle"],
    ),
    "roll": _p(
        [
            "dives and rolls",
            "does a forward roll",
            "rolls on the ground",
            "dives forward into a roll",
            "tumbles into a roll",
        ],
        ["hits the ground and rolls over", "throws {them}self into a diving somersault"],
    ),
    "cartwheel": _p(
        ["does a cartwheel", "does cartwheels", "cartwheels", "turns a cartwheel", "performs a cartwheel"],
        ["flips sideways over {their} hands", "wheels sideways onto {their} hands and back up"],
    ),
    "sit-stand": _p(
        [
            "sits down and stands up",
            "sits on a stool and stands back up",
            "sits down on a seat, then gets up",
            "takes a seat and rises again",
            "sits and then stands",
        ],
        ["perches on a stool before getting up", "lowers {them}self onto a seat and gets back up"],
    ),
    "climb": _p(
        ["climbs", "climbs up", "climbs up and back down", "goes up and comes back down", "climbs up something"],
        ["clambers up and down", "scales something and descends again"],
    ),
    "golf-swing": _p(
        ["swings a golf club", "takes a golf swing", "hits a golf ball", "does a golf swing", "tees off"],
        ["drives a golf ball down the fairway", "practises a golf stroke"],
    ),
    "soccer-kick": _p(
        ["kicks a soccer ball", "kicks a football", "shoots a soccer ball", "kicks the ball", "takes a shot at goal"],
        ["boots a football", "strikes a soccer ball with the foot"],
    ),
    "basketball": _p(
        [
            "dribbles a basketball",
            "plays basketball",
            "dribbles and shoots a basketball",
            "bounces a basketball",
            "shoots a basketball",
        ],
        ["shoots hoops", "handles a basketball"],
    ),
    "baseball-pitch": _p(
        [
            "pitches a baseball",
            "throws a baseball pitch",
            "winds up and pitches",
            "throws a pitch",
            "throws a baseball",
        ],
        ["hurls a fastball", "delivers a pitch from the mound"],
    ),
    "karate": _p(
        ["does karate", "practises karate", "performs a karate kata", "does karate moves", "does a karate form"],
        ["trains in martial arts", "runs through a martial arts routine"],
    ),
    "exercise": _p(
        [
            "exercises",
            "does a workout",
            "does jumping jacks and other exercises",
            "works out",
            "does warm-up exercises",
        ],
        ["does calisthenics", "goes through a fitness routine"],
    ),
    "balance": _p(
        [
            "balances on one leg",
            "stands on one leg",
            "balances with arms out",
            "holds a one-legged balance",
            "keeps balance on one foot",
        ],
        ["stays steady on a single leg", "poises on one foot"],
    ),
    "reach": _p(
        [
            "reaches for something",
            "reaches up for something",
            "reaches out to grab something",
            "stretches to reach something",
            "grabs for something",
        ],
        ["strains to get hold of something", "extends an arm to take something"],
    ),
    "chores": _p(
        ["does household chores", "cleans", "does some cleaning", "does housework", "scrubs and wipes"],
        ["tidies and washes up", "keeps house"],
    ),
    "drink": _p(
        ["drinks", "drinks from a bottle", "takes a drink", "has a drink", "sips a drink"],
        ["gulps down a beverage", "takes a swig"],
    ),
    "laugh": _p(
        ["laughs", "laughs out loud", "laughs hard", "bursts out laughing", "has a good laugh"],
        ["cracks up laughing", "giggles and chuckles"],
    ),
    "gesture": _p(
        [
            "gestures with {their} arms",
            "makes hand signals",
            "gestures",
            "signals with {their} hands",
            "acts out something with gestures",
        ],
        ["communicates with arm signals", "uses {their} hands to mime something"],
    ),
    "animal": _p(
        [
            "pretends to be an animal",
            "acts like an animal",
            "imitates an animal",
            "moves like an animal",
            "mimics an animal",
        ],
        ["does an animal impression", "plays the part of an animal"],
    ),
}

# Manner styles: the style words for captions of non-dance content (and of dance with a manner style).
MANNER_STYLES: dict[str, StylePhrases] = {
    # --- Bandai styles (merged across the two datasets) ---
    "active": StylePhrases(
        _s("an energetic person", "a lively person"),
        ("energetically", "actively, full of energy", "with lots of energy"),
        _s("a peppy person"),
        ("with bouncy enthusiasm",),
    ),
    "angry": StylePhrases(
        _s("an angry person", "a furious person"),
        ("angrily", "in an angry mood", "looking angry"),
        _s("an irritated person"),
        ("with clear irritation",),
    ),
    "childish": StylePhrases(
        _s("a child", "a small child", "a childlike person"),
        ("like a child", "in a childish way", "playfully, like a kid"),
        _s("a little kid"),
        ("with a child's bounce",),
    ),
    "swagger": StylePhrases(  # Bandai "chimpira" (a swaggering small-time thug) and CMU "GhettoWalk"
        (_man("a thug"), _man("a swaggering tough guy")),
        ("with a swagger", "like a street punk", "swaggering like a small-time thug"),
        (_man("a cocky hoodlum"),),
        ("with a cocky, tough-guy attitude",),
    ),
    "feminine": StylePhrases(
        (_woman("a woman"), _woman("a graceful woman")),
        ("in a feminine way", "femininely", "gracefully, in a feminine manner"),
        (_woman("a ladylike woman"),),
        ("with dainty, feminine movements",),
    ),
    "giant": StylePhrases(
        _s("a giant", "a huge, heavy person"),
        ("heavily, like a giant", "with heavy, lumbering movements", "like a big, heavy giant"),
        _s("a hulking brute"),
        ("ponderously, like an enormous person",),
    ),
    "happy": StylePhrases(
        _s("a happy person", "a cheerful person"),
        ("happily", "cheerfully", "in a happy mood"),
        _s("a joyful person"),
        ("with a spring of joy",),
    ),
    "masculine": StylePhrases(  # Bandai "masculinity" / "masculine" and CMU "MachoWalk"
        (_man("a man"), _man("a macho man"), _man("a manly guy")),
        ("in a masculine way", "in a macho manner", "like a tough man"),
        (_man("a burly guy"),),
        ("with a manly bearing",),
    ),
    "theatrical": StylePhrases(  # Bandai "musical": theatrical, like a stage musical
        _s("a stage performer", "a musical theatre actor"),
        ("theatrically", "like in a stage musical", "with theatrical flair"),
        _s("a Broadway performer"),
        ("in an over-the-top showtime way",),
    ),
    "not-confident": StylePhrases(  # Bandai "not-confident" and CMU "ShyWalk"
        _s("a shy person", "an insecure person"),
        ("timidly", "without confidence", "shyly"),
        _s("a self-conscious person"),
        ("hesitantly, lacking confidence",),
    ),
    "elderly": StylePhrases(  # Bandai "old" and "elderly"
        (Subject("an elderly person"), _man("an old man"), _woman("an old woman")),
        ("slowly, like an old person", "like an elderly person", "stiffly, as old people do"),
        (Subject("a frail senior"),),
        ("with the careful moves of an aged person",),
    ),
    "proud": StylePhrases(
        _s("a proud person", "a self-assured person"),
        ("proudly", "with {their} chest out", "with a proud bearing"),
        _s("a haughty person"),
        ("with a lofty, self-satisfied air",),
    ),
    "sad": StylePhrases(  # Bandai "sad" and CMU "SadWalk", "DepressedWalk"
        _s("a sad person", "a sorrowful person", "a depressed person"),
        ("sadly", "in a sad, dejected way", "with a sad, drooping posture"),
        _s("a gloomy person"),
        ("with a heavy heart",),
    ),
    "tired": StylePhrases(  # Bandai "tired" and "exhausted"
        _s("a tired person", "an exhausted person"),
        ("wearily", "as if exhausted", "with tired, heavy movements"),
        _s("a worn-out person"),
        ("as though drained of all energy",),
    ),
    "youthful": StylePhrases(
        _s("a young person", "a youthful person", "a teenager"),
        ("youthfully", "with youthful energy", "like a young person"),
        _s("a spry youngster"),
        ("with a youthful spring",),
    ),
    # --- CMU styles (named by the take description) ---
    "mummy": StylePhrases(
        _s("a mummy", "a shuffling mummy"),
        ("like a mummy", "like a mummy with arms stretched forward", "stiffly, like a mummy"),
        _s("an undead mummy"),
        ("in a stiff-legged mummy shuffle",),
    ),
    "slow": StylePhrases(
        _s("an unhurried person"),
        ("slowly", "at a slow pace", "unhurriedly"),
        _s("a sluggish person"),
        ("at a leisurely crawl",),
    ),
    "quick": StylePhrases(
        _s("a hurried person"),
        ("quickly", "briskly", "at a fast pace", "in a hurry"),
        _s("a person in a rush"),
        ("at a brisk clip",),
    ),
    "limp": StylePhrases(
        _s("a limping person", "a person with a bad leg"),
        ("with a limp", "limping", "favouring one leg"),
        _s("a hobbling person"),
        ("hobbling on a sore leg",),
    ),
    "injured": StylePhrases(
        _s("an injured person", "a hurt person"),
        ("as if in pain", "painfully", "as if hurt"),
        _s("a person in pain"),
        ("wincing with every move",),
    ),
    "clumsy": StylePhrases(
        _s("a clumsy person", "a klutz"),
        ("clumsily", "awkwardly", "in a clumsy, stumbling way"),
        _s("an awkward, bumbling person"),
        ("tripping over {their} own feet",),
    ),
    "cautious": StylePhrases(
        _s("a cautious person", "a careful person"),
        ("carefully", "cautiously, looking around", "warily"),
        _s("a wary person"),
        ("gingerly, glancing about",),
    ),
    "march": StylePhrases(
        _s("a soldier", "a marching soldier"),
        ("in a march", "with marching steps", "like a soldier on parade"),
        _s("a drill sergeant"),
        ("in lockstep military fashion",),
    ),
    "scared": StylePhrases(
        _s("a scared person", "a frightened person"),
        ("fearfully", "nervously, as if scared", "in fear"),
        _s("a terrified person"),
        ("trembling with fright",),
    ),
    "sneaky": StylePhrases(
        _s("a sneaky person", "a burglar"),
        ("stealthily", "sneakily", "on tiptoe, trying not to be heard"),
        _s("a prowler"),
        ("like a cat burglar",),
    ),
    "cool": StylePhrases(
        _s("a cool person", "a laid-back person"),
        ("coolly", "in a cool, relaxed way", "with a laid-back attitude"),
        _s("a chilled-out person"),
        ("with effortless cool",),
    ),
    "seductive": StylePhrases(
        _s("a seductive person"),
        ("seductively", "in a sexy way", "with swaying hips"),
        _s("a sultry person"),
        ("with a sultry sway",),
    ),
    "flamboyant": StylePhrases(
        _s("a flamboyant person", "a showy person"),
        ("flamboyantly", "lavishly", "in a showy, extravagant way"),
        _s("a dandy"),
        ("with extravagant flourishes",),
    ),
    "michael-jackson": StylePhrases(
        _s("a Michael Jackson impersonator"),
        ("in a Michael Jackson style", "like Michael Jackson", "with Michael Jackson moves"),
        _s("a pop star imitating Michael Jackson"),
        ("in the style of the King of Pop",),
    ),
}

# Dance styles: for content "dance" these verb phrases replace the content's phrasings.
DANCE_STYLES: dict[str, Phrases] = {
    "modern": _p(
        [
            "performs a modern dance",
            "dances a modern dance with ballet steps",
            "does contemporary dance",
            "dances with ballet moves",
            "performs modern ballet-style movements",
        ],
        ["does an expressive contemporary routine", "moves through a modern choreography"],
    ),
    "salsa": _p(
        [
            "dances salsa",
            "dances the salsa",
            "does salsa steps",
            "dances salsa with a partner",
            "performs a salsa dance",
        ],
        ["moves to a salsa beat", "dances a Latin salsa routine"],
    ),
    "russian": _p(
        [
            "performs a Russian folk dance",
            "does a Russian dance",
            "dances a Russian folk dance with jumps",
            "does Russian folk dance steps",
        ],
        ["does a lively Slavic folk dance", "kicks and squats in a Cossack-style dance"],
    ),
    "macarena": _p(
        ["dances the Macarena", "does the Macarena", "performs the Macarena dance", "does the Macarena arm moves"],
        ["goes through the Macarena routine", "does the Macarena with a quarter turn"],
    ),
    "chicken-dance": _p(
        [
            "does the chicken dance",
            "dances the chicken dance",
            "flaps {their} arms in the chicken dance",
            "performs the chicken dance",
        ],
        ["does the bird dance, flapping like a chicken", "dances like a chicken at a party"],
    ),
    "animal-dance": _p(
        [
            "dances like an animal",
            "does an animal dance",
            "does a playful animal dance",
            "dances while imitating an animal",
        ],
        ["grooves like a wild creature", "does a critter-style dance"],
    ),
    "lambada": _p(
        ["dances the lambada", "does the lambada", "performs a lambada dance", "dances the lambada with swaying hips"],
        ["moves to a lambada rhythm", "does a sensual Brazilian lambada"],
    ),
    "lindy-hop": _p(
        ["dances the lindy hop", "does the lindy hop", "performs a swing dance", "does a lindy hop dance"],
        ["swing dances energetically", "jives to swing music"],
    ),
    "freestyle": _p(
        ["dances freestyle", "dances and spins around", "improvises a dance", "does a freestyle dance"],
        ["makes up dance moves on the spot", "whirls around in an improvised dance"],
    ),
}

# ---------------------------------------------------------------------------------------------------------
# Bandai-Namco: names in cfg/content_label.txt and cfg/style_label.txt, mapped to the shared vocabulary.

BANDAI_CONTENTS: dict[int, tuple[str, ...]] = {
    1: ("walk", "run", "dash", "walk-back", "walk-left", "walk-right", "bow", "bye", "guide", "byebye",
        "respond", "call", "punch", "kick", "slash", "dance-long", "dance-short"),
    2: ("walk", "walk-turn-left", "walk-turn-right", "run", "wave-both-hands", "wave-left-hand",
        "wave-right-hand", "raise-up-both-hands", "raise-up-left-hand", "raise-up-right-hand"),
}  # fmt: skip
BANDAI_STYLES: dict[int, tuple[str, ...]] = {
    1: ("normal", "happy", "sad", "angry", "proud", "not-confident", "masculinity", "feminine", "childish",
        "old", "tired", "active", "musical", "giant", "chimpira"),
    2: ("active", "elderly", "exhausted", "feminine", "masculine", "normal", "youthful"),
}  # fmt: skip
BANDAI_CONTENT_MAP: dict[str, str] = {"dance-long": DANCE, "dance-short": DANCE}
BANDAI_STYLE_MAP: dict[str, str] = {
    "normal": NEUTRAL,
    "old": "elderly",
    "exhausted": "tired",
    "masculinity": "masculine",
    "chimpira": "swagger",
    "musical": "theatrical",
}
_BANDAI_NAME = re.compile(r"^dataset-([12])_([a-z]+(?:-[a-z]+)*)_([a-z]+(?:-[a-z]+)*)_(\d+)\.bvh$")


def label_bandai(filename: str) -> TakeLabel:
    """Label a Bandai take from its file name, e.g. ``dataset-2_walk-turn-left_elderly_012.bvh``.

    A leading directory is ignored; ``take`` is the name without ``.bvh``. Raises ValueError (naming the
    file) when the name does not follow ``dataset-{1,2}_{content}_{style}_{NNN}.bvh`` with a content and
    style listed in that dataset's cfg files.
    """
    name = filename.replace("\\", "/").rsplit("/", 1)[-1]
    match = _BANDAI_NAME.match(name)
    if match is None:
        raise ValueError(f"not a Bandai take name (dataset-N_content_style_NNN.bvh): {filename!r}")
    dataset, content, style = int(match.group(1)), match.group(2), match.group(3)
    if content not in BANDAI_CONTENTS[dataset]:
        raise ValueError(f"unknown content {content!r} for Bandai dataset {dataset}: {filename!r}")
    if style not in BANDAI_STYLES[dataset]:
        raise ValueError(f"unknown style {style!r} for Bandai dataset {dataset}: {filename!r}")
    return TakeLabel(
        source="bandai",
        take=name[: -len(".bvh")],
        content=BANDAI_CONTENT_MAP.get(content, content),
        style=BANDAI_STYLE_MAP.get(style, style),
    )


# ---------------------------------------------------------------------------------------------------------
# CMU actions: the committed CSV.


def _check_label(label: TakeLabel) -> None:
    if label.source not in SOURCES:
        raise ValueError(f"{label.take}: unknown source {label.source!r}")
    if label.content == CALIBRATION:
        return
    if label.content not in CONTENT_PHRASES:
        raise ValueError(f"{label.take}: content {label.content!r} is not in the vocabulary")
    if label.style in DANCE_STYLES:
        if label.content != DANCE:
            raise ValueError(f"{label.take}: dance style {label.style!r} on content {label.content!r}")
    elif label.style != NEUTRAL and label.style not in MANNER_STYLES:
        raise ValueError(f"{label.take}: style {label.style!r} is not in the vocabulary")


@lru_cache(maxsize=1)
def _cmu_action_labels() -> Mapping[str, TakeLabel]:
    text = resources.files("amd.data").joinpath(CMU_ACTIONS_CSV).read_text(encoding="utf-8")
    reader = csv.DictReader(io.StringIO(text))
    if reader.fieldnames != ["take", "content", "style", "caption"]:
        raise ValueError(f"{CMU_ACTIONS_CSV}: unexpected header {reader.fieldnames}")
    labels: dict[str, TakeLabel] = {}
    for row in reader:
        take, caption = row["take"].strip(), row["caption"].strip()
        if not take or not caption:
            raise ValueError(f"{CMU_ACTIONS_CSV}: empty take or caption in row {row}")
        if take in labels:
            raise ValueError(f"{CMU_ACTIONS_CSV}: take {take} listed twice")
        label = TakeLabel("cmu-actions", take, row["content"].strip(), row["style"].strip(), (caption,))
        _check_label(label)
        labels[take] = label
    return labels


def load_cmu_action_labels() -> dict[str, TakeLabel]:
    """Every row of the CMU-actions label table by take id, calibration takes included."""
    return dict(_cmu_action_labels())


def label_cmu_action(take: str) -> TakeLabel | None:
    """The label of a CMU-actions take (``"105_13"`` or ``"105_13.amc"``); None for a calibration take.

    Raises KeyError for a take that is not in the table.
    """
    key = take.rsplit("/", 1)[-1].removesuffix(".amc")
    labels = _cmu_action_labels()
    if key not in labels:
        raise KeyError(f"not a CMU-actions take: {take!r}")
    label = labels[key]
    return None if label.content == CALIBRATION else label


# ---------------------------------------------------------------------------------------------------------
# CMU dance (../cmu-dance/README.md, "Takes" and "Suggested captions").

_MODERN_CAPTION = "a person performs a modern dance with ballet steps such as arabesques, pirouettes and leaps"
_MODERN_STEPS: dict[str, str] = {
    "05_02": "expressive arms, pirouette",
    "05_03": "sideways arabesque, turn step, folding arms",
    "05_04": "sideways arabesque, folding arms, bending back",
    "05_05": "quasi-cou-de-pied, raised leg above hip-height, jete en tourant",
    "05_06": "cartwheel-like start, pirouettes, jete",
    "05_07": "small jetes, attitude/arabesque, shifted-axis pirouette, turn",
    "05_08": "rond de jambe in the air, jete, turn",
    "05_09": "glissade devant, glissade derriere, attitude/arabesque",
    "05_10": "glissade devant, glissade derriere, attitude/arabesque",
    "05_11": "sideways steps, pirouette",
    "05_12": "arms held high, pointe tendue a terre, upper body rotation",
    "05_13": "small jetes, pirouette",
    "05_14": "retire derriere, attitude/arabesque",
    "05_15": "retire derriere, attitude/arabesque",
    "05_16": "coupe dessous, jete en tourant",
    "05_17": "coupe dessous, grand jete en tourant",
    "05_18": "attitude/arabesque, jete en tourant, bending back",
    "05_19": "attitude/arabesque, jete en tourant, bending back",
    "05_20": "attitude/arabesque, jete en tourant, bending back",
}


def _and_list(items: str) -> str:
    parts = [p.strip() for p in items.split(",")]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _cmu_dance_table() -> dict[str, tuple[str, str, tuple[str, ...]]]:
    """take -> (content, style, base captions)."""
    man, woman = "a man dances salsa", "a woman dances salsa"
    table: dict[str, tuple[str, str, tuple[str, ...]]] = {}
    for take, steps in _MODERN_STEPS.items():
        routine = f"a person dances a modern ballet-style routine with {_and_list(steps)}"
        table[take] = (DANCE, "modern", (f"{_MODERN_CAPTION}: {steps}", routine))
    for n in range(1, 16):
        table[f"60_{n:02d}"] = (DANCE, "salsa", (f"{man} with a partner", f"{man} as one half of a couple"))
        table[f"61_{n:02d}"] = (DANCE, "salsa", (f"{woman} with a partner", f"{woman} as one half of a couple"))
    for take in ("90_30", "90_31"):
        table[take] = (DANCE, "russian", ("a person performs a Russian folk dance with jumps",))
    table["143_35"] = (DANCE, "macarena", ("a person dances the Macarena",))
    table["18_15"] = (DANCE, "chicken-dance", (
        "a person does the chicken dance",
        "a person does the chicken dance, flapping their arms like wings",
    ))  # fmt: skip
    table["55_12"] = (DANCE, "animal-dance", ("a person dances like a bear",))
    table["55_25"] = (DANCE, "animal-dance", ("a person does a playful animal dance",))
    table["55_27"] = (DANCE, "animal-dance", ("a person dances like an ant",))
    # 3ds-Max BVH format samples, not dance.
    for take in ("131_01", "131_02"):
        table[take] = ("walk", "michael-jackson", ("a person starts, walks and stops in a Michael Jackson style",))
    table["131_03"] = ("hop", "michael-jackson", ("a person starts, hops and stops in a Michael Jackson style",))
    return table


_CMU_DANCE = _cmu_dance_table()
CMU_DANCE_TAKES: tuple[str, ...] = tuple(_CMU_DANCE)


def label_cmu_dance(take: str) -> TakeLabel:
    """The label of a CMU-dance folder take (``"60_04"``, ``"05_03.amc"``, ``"131_01.bvh"``).

    The 56 AMC dance takes have content ``dance`` and the dance as style; the three 3ds-Max BVH takes of
    subject 131 are a Michael-Jackson-style walk (131_01, 131_02) and hop (131_03). Raises KeyError for
    any other take.
    """
    key = take.rsplit("/", 1)[-1]
    for ext in (".amc", ".bvh"):
        key = key.removesuffix(ext)
    if key not in _CMU_DANCE:
        raise KeyError(f"not a CMU-dance take: {take!r}")
    content, style, captions = _CMU_DANCE[key]
    return TakeLabel("cmu-dance", key, content, style, captions)


# ---------------------------------------------------------------------------------------------------------
# Captions.


def _fill(phrase: str, subject: Subject) -> str:
    return phrase.replace("{their}", subject.their).replace("{them}", subject.them)


def _plain(verbs: Iterable[str]) -> list[str]:
    """Subject + verb phrase, and the bare verb phrase ("walks and turns left")."""
    out: list[str] = []
    for verb in verbs:
        out.extend(f"{s.text} {_fill(verb, s)}" for s in NEUTRAL_SUBJECTS)
        out.append(_fill(verb, NEUTRAL_SUBJECTS[0]))
    return out


def _styled(verbs: Iterable[str], subjects: Iterable[Subject], manners: Iterable[str]) -> list[str]:
    """Style subject + verb ("an old man walks …"), verb + manner, and manner first ("slowly, …, someone …")."""
    subjects, manners = tuple(subjects), tuple(manners)
    out: list[str] = []
    for verb in verbs:
        out.extend(f"{s.text} {_fill(verb, s)}" for s in subjects)
        for manner in manners:
            for s in NEUTRAL_SUBJECTS[:2]:
                v, m = _fill(verb, s), _fill(manner, s)
                # A comma before the manner after a verb phrase with a comma or before a participle
                # ("…, then turns to their left, like an old person"; "… walks, limping").
                comma = "," in v or m.split(" ", 1)[0].endswith("ing")
                out.append(f"{s.text} {v}{', ' if comma else ' '}{m}")
                out.append(f"{m}, {s.text} {v}")
    return out


@cache
def _generated(content: str, style: str, heldout: bool) -> tuple[str, ...]:
    """The template captions of a (content, style) pair, without take-specific base captions."""
    if content == CALIBRATION:
        raise ValueError("calibration takes have no captions")
    phrases = CONTENT_PHRASES[content]
    if content == DANCE and style in DANCE_STYLES:
        dance = DANCE_STYLES[style]
        out = _plain(dance.heldout if heldout else dance.train)
    elif style == NEUTRAL:
        out = _plain(phrases.heldout if heldout else phrases.train)
    else:
        st = MANNER_STYLES[style]
        if heldout:
            out = _styled(phrases.heldout, st.subjects + st.heldout_subjects, st.manners + st.heldout_manners)
            out += _styled(phrases.train, st.heldout_subjects, st.heldout_manners)
        else:
            out = _styled(phrases.train, st.subjects, st.manners)
    return tuple(dict.fromkeys(out))


def caption_pool(label: TakeLabel, heldout: bool = False) -> tuple[str, ...]:
    """Every caption a take can get: train phrasings (with its base captions first) or held-out ones."""
    if heldout:
        return _generated(label.content, label.style, True)
    return tuple(dict.fromkeys(label.base_captions + _generated(label.content, label.style, False)))


def captions_for(label: TakeLabel, split: str, seed: int, n: int) -> list[str]:
    """``n`` distinct captions for a take, deterministic for (take, split, seed).

    ``train``, ``val`` and ``test`` draw from the train (seen) phrasings, where the take's base captions
    together weigh as much as all template captions; ``heldout`` draws from held-out phrasings only. If
    the pool has fewer than ``n`` captions, all of them are returned (in a seeded order).
    """
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    if label.content == CALIBRATION:
        raise ValueError(f"{label.take} is a calibration take and has no captions")
    rng = random.Random(f"{seed}:{label.take}:{split}")
    if split == "heldout":
        pool = list(caption_pool(label, heldout=True))
        return rng.sample(pool, min(n, len(pool)))
    base = tuple(dict.fromkeys(label.base_captions))
    generated = [c for c in _generated(label.content, label.style, False) if c not in base]
    weighted = [(c, max(1.0, len(generated) / len(base))) for c in base] + [(c, 1.0) for c in generated]
    # Weighted sampling without replacement (Efraimidis-Spirakis keys u ** (1 / w)); larger key first.
    keyed = sorted(((math.log(1.0 - rng.random()) / w, c) for c, w in weighted), reverse=True)
    return [c for _, c in keyed[:n]]


def content_vocabulary() -> list[str]:
    """All content labels (calibration excluded), sorted."""
    return sorted(CONTENT_PHRASES)


def style_vocabulary() -> list[str]:
    """All style labels (``neutral`` included), sorted."""
    return sorted({NEUTRAL, *MANNER_STYLES, *DANCE_STYLES})


def style_phrasings(style: str) -> Phrases:
    """The style's own words: subjects and manners, or dance verb phrases (pronouns left as placeholders)."""
    if style in DANCE_STYLES:
        return DANCE_STYLES[style]
    st = MANNER_STYLES[style]
    return Phrases(
        tuple(s.text for s in st.subjects) + st.manners,
        tuple(s.text for s in st.heldout_subjects) + st.heldout_manners,
    )


def content_phrasings(content: str) -> Phrases:
    """The content's verb phrases (pronouns left as ``{their}``/``{them}`` placeholders)."""
    return CONTENT_PHRASES[content]


def all_labels(bandai_names: Iterable[str] = ()) -> list[TakeLabel]:
    """Labels of the given Bandai file names, every CMU-actions take (no calibration) and every CMU-dance take."""
    labels = [label_bandai(name) for name in bandai_names]
    labels += [lab for lab in _cmu_action_labels().values() if lab.content != CALIBRATION]
    labels += [label_cmu_dance(take) for take in CMU_DANCE_TAKES]
    return labels
