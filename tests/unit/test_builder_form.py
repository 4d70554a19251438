"""The study builder's mapping (avlab_core/definition/builder_form.py): form <-> data, both
ways, nothing lost; every shipped template opens in the builder and comes back the same."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from avlab_core.definition import builder_form as bf
from avlab_core.definition import load_definition
from avlab_core.kinds import BLOCK_KINDS
from tests.conftest import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("*/experiment.yaml"))


def through_the_browser(form: dict[str, Any]) -> Any:
    """The form as the page sends it back: JSON."""
    return json.loads(json.dumps(form))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.parent.name)
def test_every_template_opens_in_the_builder_and_comes_back_unchanged(path: Path) -> None:
    data = bf.load_data(path.read_text(encoding="utf-8"))
    form = bf.to_form(data)
    back = bf.from_form(through_the_browser(form))
    assert bf.same(back, data)
    assert bf.same(bf.load_data(bf.to_yaml(back)), data)
    # What the YAML says is what the loader makes of it: the same trials and clips.
    assert load_definition(bf.to_yaml(back)).trials == load_definition(path.read_text()).trials
    # Each block is shown by its kind's fields: its id and kind are never "kept".
    assert all({"id", "kind"} <= set(b["fields"]) for b in form["blocks"])


def test_the_paper_and_mos_are_all_fields_but_what_the_form_cannot_say() -> None:
    tutor = bf.to_form(bf.load_data((ROOT / "examples/tutor/experiment.yaml").read_text()))
    mos = bf.to_form(bf.load_data((ROOT / "examples/mos/experiment.yaml").read_text()))
    assert tutor["study"]["kept"] == {} and all(not b["kept"] for b in tutor["blocks"])
    assert mos["study"]["kept"] == {} and all(not b["kept"] for b in mos["blocks"])
    ident = tutor["blocks"][1]["fields"]
    assert ident["order"] == {"shuffle": "true", "max_run": "audio=3, visual=3"}
    assert ident["trials"]["factorial"]["factorial"] == "situation, audio, visual"
    assert tutor["study"]["fields"]["factors"][0] == {
        "name": "situation",
        "role": "context",
        "levels": "correct, same_mistake, different_mistake",
    }


def test_what_the_form_cannot_say_is_kept_as_written() -> None:
    data = {
        "slug": "s",
        "title": "T",
        "consent": "C",
        "lists": [{"id": "a", "blocks": ["b1"]}],  # no field for lists
        "quota": 2.5,  # a number of the wrong type: shown as written, validation names it
        "blocks": [
            {
                "id": "b1",
                "kind": "forced_choice",
                "choices": [{"id": "a", "label": "x", "key": 1}],  # a number, not a key
                "order": {"shuffle": True, "surprise": 1},  # a key the record lacks
                "trials": [{"id": "t", "target": "c"}],
            }
        ],
    }
    form = bf.to_form(data)
    assert set(form["study"]["kept"]) == {"lists", "quota"}
    assert set(form["blocks"][0]["kept"]) == {"choices", "order"}
    assert "surprise: 1" in form["blocks"][0]["kept"]["order"]
    assert form["blocks"][0]["fields"]["trials"]["mode"] == "listed"
    assert bf.same(bf.from_form(through_the_browser(form)), data)


def test_typed_values_become_the_definition_and_blank_fields_are_left_out() -> None:
    form = {
        "study": {"fields": {"slug": "s", "title": "T", "consent": "C", "quota": ""}, "kept": {}},
        "blocks": [
            {
                "fields": {
                    "id": "b",
                    "kind": "rating",
                    "answer": {"replays": "2", "time_limit_s": "7.5", "allowed": ""},
                    "order": {"shuffle": "false", "max_run": "system = 2"},
                    "scale": {"points": "5", "labels": "Bad\nPoor\n\nFair\nGood\nExcellent\n"},
                    "trials": {"mode": "factorial", "factorial": {"factorial": "a , b"}},
                },
                "kept": {},
            }
        ],
    }
    block = bf.from_form(form)["blocks"][0]
    assert block["answer"] == {"replays": 2, "time_limit_s": 7.5}
    assert block["order"] == {"shuffle": False, "max_run": {"system": 2}}
    assert block["scale"]["labels"] == ["Bad", "Poor", "Fair", "Good", "Excellent"]
    assert block["trials"] == {"factorial": ["a", "b"]}
    # A number typed wrong stays text, so the definition's validation names the field.
    form["blocks"][0]["fields"]["answer"]["replays"] = "two"
    assert bf.from_form(form)["blocks"][0]["answer"]["replays"] == "two"


def test_the_requirements_people_ask_for_are_fields_not_kept_yaml() -> None:
    data = {
        "requirements": {
            "fullscreen": True,
            "time_limit_minutes": 30,
            "min_mbps": 2.5,
            "slow_connection": "refuse",
            "viewing_distance": {"method": "blind_spot", "repetitions": 3, "video_width_deg": 20.0},
        }
    }
    form = through_the_browser(bf.to_form(data))
    assert form["study"]["kept"] == {}
    fields = form["study"]["fields"]["requirements"]
    assert fields["viewing_distance.method"] == "blind_spot"
    assert fields["viewing_distance.video_width_deg"] == "20.0"
    assert bf.from_form(form) == data


def test_a_malformed_form_is_refused_naming_the_part() -> None:
    with pytest.raises(bf.BadForm, match="blocks must be a list"):
        bf.from_form({"study": {"fields": {}, "kept": {}}, "blocks": {}})
    with pytest.raises(bf.BadForm, match="rows must be a list"):
        bf.from_form({"study": {"fields": {"factors": "x"}, "kept": {}}, "blocks": []})


def test_yaml_that_is_not_yaml_is_said_in_plain_words() -> None:
    with pytest.raises(bf.DefinitionError) as caught:
        bf.load_data("slug: a\n\ttitle: b\n")
    assert "tab character" in caught.value.issues[0].message


def test_the_files_a_naming_pattern_needs() -> None:
    data = bf.load_data((ROOT / "examples/tutor/experiment.yaml").read_text())
    found = {p.clip: p for p in bf.pattern_files(data)}
    judged = found["tutor_{situation}_{audio}_{visual}"]
    assert len(judged.files) == 2 * 48  # a track and its audio per combination
    assert "media/tutor_same_mistake_sad_angry.track.json" in judged.files
    assert found["learner_sentence"].files == ("media/learner_sentence.m4a",)
    mos = bf.pattern_files(bf.load_data((ROOT / "examples/mos/experiment.yaml").read_text()))
    assert all(p.made and not p.files for p in mos)
    assert bf.pattern_files({"media": {"c_{x}": {"video": "v/{x}.mp4"}}})[0].problem == (
        "names no factor: x"
    )


def test_the_layout_offers_every_registered_kind_with_its_fields() -> None:
    layout = bf.layout()
    assert set(layout["kinds"]) == set(BLOCK_KINDS)
    keys = {kind: [d["key"] for d in fields] for kind, fields in layout["kinds"].items()}
    assert keys["forced_choice"][:2] == ["id", "kind"]
    assert {
        "choices",
        "practice",
        "trials",
        "catch",
        "order",
        "breaks",
        "answer",
        "feedback",
    } <= set(keys["forced_choice"])
    assert {"test", "calibration", "trials", "pass_score", "attempts", "on_fail"} <= set(
        keys["headphone_check"]
    )
    hearing_trials = next(d for d in layout["kinds"]["headphone_check"] if d["key"] == "trials")
    assert hearing_trials["widget"] == "number"


# --- round trips, for any data and any form -------------------------------------------------

# Printable text: a definition is a YAML file, whose reader refuses control characters
# written as they are (ruamel writes them so, rather than escaped).
_text = st.text(
    st.characters(codec="utf-8", exclude_categories=("Cs", "Cc", "Zl", "Zp")), max_size=12
)
_scalar = st.one_of(st.none(), st.booleans(), st.integers(-5, 200), st.floats(-10, 10), _text)
_value = st.recursive(
    _scalar,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(_text.filter(bool), inner, max_size=4)
    ),
    max_leaves=12,
)
# Keys the form knows (to hit its fields with values of every shape) and any others.
_study_keys = st.sampled_from([*bf.STUDY_FIELDS, "lists", "surprise"])
_block_keys = st.sampled_from(
    ["id", "title", "prompt", "choices", "order", "answer", "trials", "scale", "pairs", "x"]
)
_ids = st.from_regex(r"[a-z][a-z0-9_]{0,6}", fullmatch=True)
_block = st.builds(
    lambda kind, rest: {"kind": kind, **rest},
    st.sampled_from([*BLOCK_KINDS, "nonsense"]),
    st.dictionaries(
        _block_keys, _value | st.lists(st.fixed_dictionaries({"id": _ids}), max_size=3)
    ),
)
_data = st.builds(
    lambda rest, blocks: {**rest, **({"blocks": blocks} if blocks is not None else {})},
    st.dictionaries(_study_keys, _value, max_size=6),
    st.none() | st.lists(_block, max_size=3) | _value,
)


@settings(max_examples=150, deadline=None)
@given(_data)
def test_any_data_comes_back_from_the_form_as_it_was(data: dict[str, Any]) -> None:
    back = bf.from_form(through_the_browser(bf.to_form(data)))
    assert bf.same(back, data)


@settings(max_examples=100, deadline=None)
@given(_data)
def test_the_yaml_written_reads_back_as_the_data(data: dict[str, Any]) -> None:
    assert bf.same(bf.load_data(bf.to_yaml(data)), data)


_field_text = st.from_regex(r"[A-Za-z0-9_{}][A-Za-z0-9_{}. ]{0,10}[A-Za-z0-9_}]", fullmatch=True)
_form = st.builds(
    lambda title, levels, replays, shuffle: {
        "study": {
            "fields": {
                "slug": "s",
                "title": title,
                "consent": "C",
                "factors": [{"name": "f", "levels": ", ".join(levels)}],
            },
            "kept": {},
        },
        "blocks": [
            {
                "fields": {
                    "id": "b",
                    "kind": "forced_choice",
                    "answer": {"replays": str(replays)},
                    "order": {"shuffle": shuffle},
                },
                "kept": {},
            }
        ],
    },
    _field_text,
    st.lists(_ids, min_size=1, max_size=4),
    st.integers(0, 9),
    st.sampled_from(["true", "false"]),
)


@settings(max_examples=100, deadline=None)
@given(_form)
def test_any_form_comes_back_from_its_data_as_it_was(form: dict[str, Any]) -> None:
    assert bf.to_form(bf.from_form(form)) == form
