"""Phoneme symbols -> viseme classes: the one table the model, the readers and the simulator use.

25 classes, as many as the paper used for Swedish (section 4.2); each groups phonemes whose
visible articulation (jaw, lips, tongue tip) is alike. Swedish needs more vowel classes than
English: outrounded /y ø/ and inrounded /ʉ ɵ/ look different, and the retroflexes and the two
fricatives /ɧ/ and /ɕ/ have their own lip shapes.

Symbols come in three alphabets: the mnemonics eSpeak NG's Swedish voice reports in its phoneme
events (stress marks ``'`` and ``,`` in front are ignored), IPA (from a TextGrid) and ARPAbet
(from an English forced aligner; stress digits are ignored). A few single capitals mean different
phonemes in eSpeak and ARPAbet (``N S W Y``); without an ``alphabet`` argument eSpeak wins.
"""

from __future__ import annotations

VISEMES: tuple[str, ...] = (
    "sil",  # pause, rest position
    "PP",  # p b m: bilabial closure
    "FF",  # f v: lower lip to upper teeth
    "DD",  # t d n (and English θ ð): dental/alveolar, tongue tip up, lips free
    "LL",  # l: tongue tip up, jaw fairly open
    "SS",  # s z: narrow jaw, spread-ish lips
    "RR",  # r (Swedish front r), English r and ɝ
    "RX",  # ʂ ʈ ɖ ɳ ɭ: Swedish retroflexes, tongue tip curled up
    "SJ",  # ɧ (sj-sound): protruded, rounded lips
    "TJ",  # ɕ ʃ ʒ tʃ dʒ (tj-sound, English sh/ch): protruded lips, narrow jaw
    "KK",  # k g ŋ: velar, lips free
    "JJ",  # j: palatal glide, spread
    "HH",  # h and eSpeak's ';': transparent, takes its neighbours' shape
    "ii",  # iː: close front spread
    "ih",  # ɪ: short i
    "ee",  # eː e
    "ae",  # ɛ ɛː æ æː: open-mid front
    "yy",  # y yː ʏ: close front outrounded
    "oe",  # ø øː œ œː: mid front rounded
    "uu",  # uː ʊ w: close back rounded, protruded
    "uh",  # ʉ ʉː ɵ: Swedish inrounded (compressed) central
    "oo",  # oː ɔ o: back rounded
    "aa",  # ɑː ɑ: long open back
    "a",  # a ʌ: short open
    "schwa",  # ə ɐ: reduced vowel, small jaw
)

ALPHABETS: tuple[str, ...] = ("espeak", "ipa", "arpabet")

# eSpeak NG Swedish voice ("sv"): every mnemonic its phoneme events report for a set of Swedish
# sentences including "Linköping" (listed with espeak_TextToPhonemes and espeak_Synth phoneme
# events of espeakng-loader 0.2.4), plus the vowels of other eSpeak versions ("2:", "9", "C").
ESPEAK_SV: dict[str, str] = {
    "_": "sil", "_:": "sil", "_!": "sil", "_^_": "sil", "||": "sil", "|": "sil",
    "p": "PP", "b": "PP", "m": "PP",
    "f": "FF", "v": "FF",
    "t": "DD", "d": "DD", "n": "DD", "T": "DD", "D": "DD",
    "l": "LL", "L": "LL",
    "s": "SS", "z": "SS",
    "R": "RR", "r": "RR", "*": "RR", "R2": "RR",
    "s.": "RX", "t.": "RX", "d.": "RX", "n.": "RX", "l.": "RX", "rs": "RX", "rt": "RX",
    "rd": "RX", "rn": "RX", "rl": "RX",
    "sx": "SJ", "x": "SJ",
    "S;": "TJ", "S": "TJ", "C": "TJ", "tS": "TJ", "dZ": "TJ", "Z": "TJ",
    "k": "KK", "g": "KK", "N": "KK",
    "j": "JJ",
    "h": "HH", ";": "HH",
    "i:": "ii", "i": "ii",
    "I": "ih",
    "e:": "ee", "e": "ee",
    "E": "ae", "E:": "ae", "&": "ae", "&:": "ae", "a&": "ae",
    "y": "yy", "y:": "yy", "Y": "yy",
    "Y:": "oe", "W": "oe", "W:": "oe", "2": "oe", "2:": "oe", "9": "oe", "9:": "oe",
    "u:": "uu", "U": "uu", "u": "uu", "w": "uu",
    "u-": "uh", "u-:": "uh", "8": "uh", "8:": "uh", "}": "uh", "}:": "uh",
    "o:": "oo", "O": "oo", "o": "oo", "O:": "oo",
    "A:": "aa", "A": "aa",
    "a": "a", "a:": "a", "V": "a",
    "E-": "schwa", "@": "schwa", "@-": "schwa", "3": "schwa",
}  # fmt: skip

IPA: dict[str, str] = {
    "p": "PP", "b": "PP", "m": "PP", "ɱ": "FF",
    "f": "FF", "v": "FF", "ʋ": "FF",
    "t": "DD", "d": "DD", "n": "DD", "θ": "DD", "ð": "DD", "ɾ": "DD", "ts": "DD",
    "l": "LL", "ɫ": "LL",
    "s": "SS", "z": "SS",
    "r": "RR", "ʁ": "RR", "ʀ": "RR", "ɹ": "RR", "ɝ": "RR", "ɚ": "RR",
    "ʂ": "RX", "ʈ": "RX", "ɖ": "RX", "ɳ": "RX", "ɭ": "RX",
    "ɧ": "SJ", "x": "SJ",
    "ɕ": "TJ", "ʃ": "TJ", "ʒ": "TJ", "ç": "TJ", "tʃ": "TJ", "dʒ": "TJ", "tɕ": "TJ",
    "k": "KK", "ɡ": "KK", "g": "KK", "ŋ": "KK",
    "j": "JJ",
    "h": "HH", "ɦ": "HH", "ʔ": "HH",
    "i": "ii",
    "ɪ": "ih", "ɨ": "ih",
    "e": "ee",
    "ɛ": "ae", "æ": "ae",
    "y": "yy", "ʏ": "yy",
    "ø": "oe", "œ": "oe",
    "u": "uu", "ʊ": "uu", "w": "uu", "ʍ": "uu", "ɯ": "uu",
    "ʉ": "uh", "ɵ": "uh",
    "o": "oo", "ɔ": "oo", "ɒ": "oo", "ɤ": "oo",
    "ɑ": "aa",
    "a": "a", "ʌ": "a", "ɐ": "a",
    "ə": "schwa", "ɘ": "schwa",
}  # fmt: skip

ARPABET: dict[str, str] = {
    "SIL": "sil", "SP": "sil", "SPN": "sil", "PAU": "sil",
    "P": "PP", "B": "PP", "M": "PP",
    "F": "FF", "V": "FF",
    "T": "DD", "D": "DD", "N": "DD", "TH": "DD", "DH": "DD", "DX": "DD",
    "L": "LL", "EL": "LL",
    "S": "SS", "Z": "SS",
    "R": "RR", "ER": "RR", "AXR": "RR",
    "SH": "TJ", "ZH": "TJ", "CH": "TJ", "JH": "TJ",
    "K": "KK", "G": "KK", "NG": "KK",
    "Y": "JJ",
    "HH": "HH",
    "IY": "ii", "IH": "ih", "EH": "ae", "AE": "ae",
    "UW": "uu", "UH": "uu", "W": "uu",
    "AO": "oo", "AA": "aa", "AH": "a", "AX": "schwa",
    "EN": "DD", "EM": "PP",
}  # fmt: skip

# Diphthongs get two targets, the first half of the segment for the onset and the second for the
# offset (synthesis-notes C6).
DIPHTHONGS: dict[str, dict[str, tuple[str, str]]] = {
    "arpabet": {
        "AY": ("a", "ih"),
        "AW": ("a", "uu"),
        "OY": ("oo", "ih"),
        "EY": ("ee", "ih"),
        "OW": ("oo", "uu"),
    },
    "ipa": {
        "aɪ": ("a", "ih"),
        "aʊ": ("a", "uu"),
        "ɔɪ": ("oo", "ih"),
        "eɪ": ("ee", "ih"),
        "oʊ": ("oo", "uu"),
        "əʊ": ("schwa", "uu"),
        "aj": ("a", "JJ"),
        "ɛj": ("ae", "JJ"),
        "ɔj": ("oo", "JJ"),
    },
    "espeak": {"aI": ("a", "ih"), "aU": ("a", "uu"), "OI": ("oo", "ih"), "eI": ("ee", "ih")},
}

_TABLES: dict[str, dict[str, str]] = {"espeak": ESPEAK_SV, "ipa": IPA, "arpabet": ARPABET}
# Marks that do not change the visible articulation: stress, syllabicity, ties, aspiration.
_IPA_MARKS = "ˈˌ\u0361\u035c\u0329\u032f\u0325\u030a\u02b0\u02b2\u02e0\u0303.-"
_LENGTH_MARKS = ("ː", "ˑ", ":")


def _strip_espeak(symbol: str) -> str:
    return symbol.lstrip("',%=")


def _strip_ipa(symbol: str) -> str:
    return "".join(ch for ch in symbol if ch not in _IPA_MARKS)


def _strip_arpabet(symbol: str) -> str:
    return symbol.upper().rstrip("012")


_STRIPPERS = {"espeak": _strip_espeak, "ipa": _strip_ipa, "arpabet": _strip_arpabet}


def _lookup(symbol: str, alphabet: str) -> tuple[str, ...] | None:
    """Return the viseme(s) of a symbol in one alphabet, or None if it is not in its table."""
    key = _STRIPPERS[alphabet](symbol)
    if alphabet == "espeak" and key.startswith("_"):
        return ("sil",)
    candidates = [key]
    # A length mark does not change the class when the short symbol is known (geminate k:, iː).
    for mark in _LENGTH_MARKS:
        if key.endswith(mark):
            candidates.append(key[: -len(mark)])
    if alphabet == "ipa":
        candidates += [c.replace("ː", "").replace("ˑ", "") for c in candidates]
    for candidate in candidates:
        if candidate in DIPHTHONGS[alphabet]:
            return DIPHTHONGS[alphabet][candidate]
        if candidate in _TABLES[alphabet]:
            return (_TABLES[alphabet][candidate],)
    return None


def visemes_of(symbol: str, alphabet: str | None = None) -> tuple[str, ...]:
    """Return the viseme classes of a phoneme symbol: one, or two for a diphthong.

    ``alphabet`` is "espeak", "ipa" or "arpabet"; None tries them in that order. Unknown symbols
    raise ValueError naming the symbol.
    """
    if alphabet is not None and alphabet not in ALPHABETS:
        raise ValueError(f"unknown alphabet {alphabet!r}; expected one of {ALPHABETS}")
    for name in (alphabet,) if alphabet else ALPHABETS:
        found = _lookup(symbol, name)
        if found is not None:
            return found
    where = f"the {alphabet} table" if alphabet else "the eSpeak, IPA or ARPAbet tables"
    raise ValueError(f"phoneme symbol {symbol!r} is not in {where} (synthesis/visemes.py)")


def viseme_of(symbol: str, alphabet: str | None = None) -> str:
    """Return the viseme class of a phoneme symbol (a diphthong's onset class)."""
    return visemes_of(symbol, alphabet)[0]


def viseme_table() -> dict[str, dict[str, str]]:
    """Return the whole table as plain dicts, alphabet -> symbol -> class (diphthongs as 'a+b')."""
    table = {name: dict(entries) for name, entries in _TABLES.items()}
    for name, entries in DIPHTHONGS.items():
        table[name].update({symbol: "+".join(pair) for symbol, pair in entries.items()})
    return table


# The vowel classes (what a syllable count or a pitch accent looks for).
VOWEL_VISEMES: frozenset[str] = frozenset("ii ih ee ae yy oe uu uh oo aa a schwa".split())


def viseme_or_silence(symbol: str) -> str:
    """Return the viseme class of a symbol, or "sil" for one the table does not know.

    For acoustic analyses that must not stop at an aligner's odd label (noise marks, "spn").
    """
    try:
        return viseme_of(symbol)
    except ValueError:
        return "sil"
