"""The phoneme -> viseme table: eSpeak NG Swedish mnemonics, IPA and ARPAbet."""

import pytest

from synthesis.visemes import ESPEAK_SV, VISEMES, viseme_of, viseme_table, visemes_of

# Every mnemonic eSpeak NG's Swedish voice reported in its phoneme events for 25 Swedish sentences
# including "Linköping" (espeakng-loader 0.2.4, listed once by hand; see synthesis/visemes.py).
ESPEAK_EVENTS = (
    "'8 'A: 'E 'E: 'I 'O 'W 'Y: 'a 'e: 'i: 'o: 'u- 'u: 'y 'y: ,8 ,A: ,E ,I ,O ,a ,e: ; A: E E- "
    "E: I N O R S S; U Y: _ _! _: a b d e: f g h i: j k k: l m n o: p s s. sx t t: u- u: v"
).split()


def test_twenty_five_classes_as_in_the_paper() -> None:
    assert len(VISEMES) == 25
    assert len(set(VISEMES)) == 25


@pytest.mark.parametrize("symbol", ESPEAK_EVENTS)
def test_every_reported_espeak_mnemonic_has_a_class(symbol: str) -> None:
    assert viseme_of(symbol) in VISEMES


def test_contract_examples() -> None:
    got = [viseme_of(s) for s in ("l", "I", "n", "C", "2:", "p", "i:", "N", "_:")]
    assert got == ["LL", "ih", "DD", "TJ", "oe", "PP", "ii", "KK", "sil"]


def test_linkoping_in_three_alphabets_agrees() -> None:
    espeak = ["l", "'I", "N", "S;", "Y:", "p", ",I", "N"]
    ipa = ["l", "ɪ", "ŋ", "ɕ", "øː", "p", "ɪ", "ŋ"]
    assert [viseme_of(s) for s in espeak] == [viseme_of(s, "ipa") for s in ipa]


def test_bilabials_share_the_closure_class() -> None:
    for symbol, alphabet in [("p", "espeak"), ("b", "ipa"), ("M", "arpabet"), ("B1", "arpabet")]:
        assert viseme_of(symbol, alphabet) == "PP"


def test_alphabet_resolves_capitals_that_differ() -> None:
    assert viseme_of("N") == "KK"  # eSpeak /ŋ/
    assert viseme_of("N", "arpabet") == "DD"  # ARPAbet /n/
    assert viseme_of("S") == "TJ"
    assert viseme_of("S", "arpabet") == "SS"


def test_arpabet_stress_digits_and_diphthongs() -> None:
    assert viseme_of("IY1") == "ii"
    assert visemes_of("AY1") == ("a", "ih")
    assert viseme_of("AY1") == "a"
    assert visemes_of("aɪ", "ipa") == ("a", "ih")


def test_length_and_stress_marks_do_not_change_the_class() -> None:
    assert viseme_of("ˈɑː", "ipa") == viseme_of("ɑ", "ipa") == "aa"
    assert viseme_of("k:") == viseme_of("k")


def test_unknown_symbol_raises_naming_it() -> None:
    with pytest.raises(ValueError, match="'Q#'"):
        viseme_of("Q#")
    with pytest.raises(ValueError, match="alphabet"):
        viseme_of("p", "klingon")


def test_table_values_are_classes() -> None:
    for entries in viseme_table().values():
        for value in entries.values():
            assert all(part in VISEMES for part in value.split("+"))
    assert set(ESPEAK_SV.values()) <= set(VISEMES)
