"""The study builder end to end in headless Chromium, against `avlab serve` (issue 18).

The instance's first account (made as `avlab create-user` makes it) creates a new account on
the Accounts page, as the README says further accounts are made. The new account opens the MOS
template in the builder, changes its title in the form and creates it (avlab makes every clip:
nothing to upload), changes its prompt in *Edit in builder* and saves it, and sees the YAML
side edited (a mistake leaves the form as it was, a valid text fills it). Then it builds the
paper's tutor study in the builder's form alone (factors, clip naming patterns, blocks with
practice, feedback, order constraints, breaks, answer rules, pairs, questions, requirements,
completion), never typing in the YAML box, and the definition the form wrote expands to the
very trials and clips of the shipped study. The files the patterns need are listed beside the
form; they are uploaded, a trial is previewed (a pilot), an open link is answered by a
participant (three trials in the browser, the rest through the API), and the export and the
report come out complete. The builder is photographed at 1280 and 390 px.

The MOS study's own participants, export and report are not run again here: a MOS study made
from the same template is answered by mouse, keys and touch and exported in
tests/e2e/test_kind_rating.py, and reported in tests/analysis/test_ratings_report.py (one
browser run per kind keeps the suite under 15 minutes).
"""

from __future__ import annotations

import csv
import io
import re
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Locator, Page

from app.export import verify_export
from avlab_core.definition import load_definition
from tests.e2e.conftest import LiveServer, answer_through_api, serve_study
from tests.e2e.test_tutor_study import consent_and_demographics, press_start, step, wait_saved

pytestmark = pytest.mark.e2e
NO_SHOTS = {"intro", "feedback", "break", "forced_choice", "pairwise", "questions"}
PASSWORD = "builder-password"


@pytest.fixture
def empty_server(sqlite_template: dict[str, Any], tmp_path: Path) -> Iterator[LiveServer]:
    """`avlab serve` with only the instance's first account and no study."""
    yield from serve_study(sqlite_template, tmp_path, None, 0)


def log_in(page: Page, url: str, name: str, password: str) -> None:
    """Log in through the console's form."""
    page.goto(f"{url}/console/login")
    page.fill("input[name=username]", name)
    page.fill("input[name=password]", password)
    page.click("button[type=submit]")
    page.wait_for_selector("text=Your studies")


def synced(page: Page) -> None:
    """Wait until the YAML beside the form is the form's."""
    page.wait_for_function("document.body.dataset.builder === 'synced'", timeout=20_000)


def own(scope: Locator, key: str) -> Locator:
    """The control of a field of this block or row itself (not of a row inside it)."""
    return scope.locator(f":scope > .bf-field > [data-key='{key}']")


def fill(scope: Locator, values: dict[str, str]) -> None:
    """Type into (or choose in) the fields of a scope by their keys."""
    for key, value in values.items():
        control = scope.locator(f"[data-key='{key}']").first
        if control.evaluate("e => e.tagName") == "SELECT":
            control.select_option(value)
        else:
            control.fill(value)


def add_rows(scope: Locator, field: str, rows: list[dict[str, str]]) -> None:
    """Add one row per mapping to the rows field ``field`` of a scope and fill it in."""
    fieldset = scope.locator(f"fieldset[data-field='{field}']").first
    for row in rows:
        fieldset.locator(":scope > .bf-add").click()
        fill(fieldset.locator(":scope > .bf-row").last, row)


def add_block(page: Page, kind: str, values: dict[str, str]) -> Locator:
    """Add a block of ``kind``, fill its own fields; return its card."""
    page.select_option(".bf-add-block select", kind)
    page.click("#bf-add-block")
    card = page.locator(".bf-block").last
    for key, value in values.items():
        control = own(card, key)
        if control.evaluate("e => e.tagName") == "SELECT":
            control.select_option(value)
        else:
            control.fill(value)
    return card


def group(card: Locator, field: str, values: dict[str, str]) -> None:
    """Fill the fields of a block's group (order, answer, breaks, trials...)."""
    fill(card.locator(f"fieldset[data-field='{field}']").first, values)


def pair(name: str, situation: str, audio: str, learner: str) -> dict[str, str]:
    """One pair of the preference test: the bimodal clip against the unimodal one."""
    context = f"learner_sentence, tutor_correction, learner_{learner}"
    return {
        "id": name,
        "levels": f"situation={situation}, audio={audio}",
        "stimuli.0.id": f"{name}_bimodal",
        "stimuli.0.condition": "bimodal",
        "stimuli.0.levels": f"visual={audio}",
        "stimuli.0.context": context,
        "stimuli.0.target": f"tutor_{situation}_{audio}_{audio}",
        "stimuli.1.id": f"{name}_unimodal",
        "stimuli.1.condition": "unimodal",
        "stimuli.1.levels": "visual=neutral",
        "stimuli.1.context": context,
        "stimuli.1.target": f"tutor_{situation}_{audio}_neutral",
    }


def build_tutor(page: Page) -> None:
    """Build the paper's study in the form (the YAML box is never typed in)."""
    study = page.locator(".bf-study")
    fill(
        study,
        {
            "slug": "tutor-built",
            "title": "Känslor hos en talande lärare",
            "language": "sv",
            "consent": "Du deltar i ett test om en talande lärare. Det tar 20 minuter.",
        },
    )
    emotions = "neutral, happy, sad, angry"
    add_rows(
        study,
        "factors",
        [
            {
                "name": "situation",
                "role": "context",
                "levels": "correct, same_mistake, different_mistake",
            },
            {"name": "audio", "role": "audio", "levels": emotions},
            {"name": "visual", "role": "visual", "levels": emotions},
        ],
    )
    add_rows(
        study,
        "media",
        [
            {"name": "learner_sentence", "video": "media/learner_sentence.webm"},
            {
                "name": "learner_{situation}",
                "for_each": "situation",
                "video": "media/learner_{situation}.webm",
            },
            {"name": "tutor_correction", "video": "media/tutor_correction.webm"},
            {
                "name": "tutor_{situation}_{audio}_{visual}",
                "for_each": "situation, audio, visual",
                "video": "media/tutor_{situation}_{audio}_{visual}.webm",
            },
        ],
    )
    fill(
        study.locator("fieldset[data-field='completion']"),
        {"message": "Tack!", "code": "LINKOPING-2026"},
    )
    fill(
        study.locator("fieldset[data-field='requirements']"),
        {"fullscreen": "false", "devices": "desktop, tablet, phone"},
    )
    add_rows(
        study, "exclusions", [{"rule": "target_not_played_to_end"}, {"rule": "autoplay_blocked"}]
    )

    ident = add_block(
        page,
        "forced_choice",
        {
            "id": "identification",
            "title": "Test 1",
            "instructions": "Välj känslan.",
            "prompt": "Vilken känsla visar läraren?",
            "feedback": "visual",
        },
    )
    add_rows(
        ident,
        "choices",
        [
            {"id": "angry", "label": "Arg", "key": "1"},
            {"id": "neutral", "label": "Neutral", "key": "2"},
            {"id": "happy", "label": "Glad", "key": "3"},
            {"id": "sad", "label": "Ledsen", "key": "4"},
        ],
    )
    own(ident, "choice_order").select_option("fixed")
    add_rows(
        ident,
        "practice",
        [
            {
                "id": "practice_neutral",
                "levels": "situation=correct, audio=neutral, visual=neutral",
                "context": "learner_sentence, tutor_correction, learner_correct",
                "target": "tutor_correct_neutral_neutral",
            }
        ],
    )
    group(
        ident,
        "trials",
        {
            "factorial": "situation, audio, visual",
            "id": "{situation}-{audio}-{visual}",
            "context": "learner_sentence, tutor_correction, learner_{situation}",
            "target": "tutor_{situation}_{audio}_{visual}",
        },
    )
    group(ident, "order", {"shuffle": "true", "max_run": "audio=3, visual=3"})
    group(ident, "breaks", {"every": "16"})
    group(ident, "answer", {"allowed": "after_target", "replays": "1"})

    pref = add_block(
        page,
        "pairwise",
        {
            "id": "preference",
            "title": "Test 2",
            "instructions": "Välj det samtal du föredrar.",
            "prompt": "Vilket samtal föredrar du?",
            "conditions": "bimodal, unimodal",
            "ab_order": "balanced",
        },
    )
    add_rows(
        pref,
        "pairs",
        [
            pair("happy", "correct", "happy", "correct"),
            pair("angry", "same_mistake", "angry", "same_mistake"),
            pair("sad", "different_mistake", "sad", "different_mistake"),
        ],
    )
    group(pref, "order", {"shuffle": "true"})
    group(pref, "answer", {"allowed": "after_target", "replays": "2"})

    exit_block = add_block(page, "questionnaire", {"id": "exit", "title": "Till sist"})
    add_rows(
        exit_block,
        "questions",
        [
            {"id": "would_use", "type": "yes_no", "text": "Skulle du vilja använda den?"},
            {
                "id": "comments",
                "type": "text",
                "text": "Kommentarer (frivilligt)",
                "required": "false",
            },
        ],
    )
    synced(page)


def _zip(data: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return {name: zf.read(name) for name in zf.namelist()}


def _rows(files: dict[str, bytes], name: str) -> list[dict[str, str]]:
    member = next(n for n in files if n.endswith("/" + name))
    return list(csv.DictReader(io.StringIO(files[member].decode("utf-8"))))


def _download(page: Page, selector: str) -> bytes:
    with page.expect_download() as info:
        page.click(selector)
    return Path(info.value.path()).read_bytes()


def test_a_new_account_builds_two_studies_without_typing_yaml(
    empty_server: LiveServer, browser: Browser, page: Page, tutor_dir: Path, tmp_path: Path
) -> None:
    url = empty_server.url
    # The administrator makes the experimenter's account; the experimenter logs in.
    log_in(page, url, "e2e", "e2e-password")
    page.goto(f"{url}/console/accounts")
    page.fill("#new-username", "maja")
    page.fill("#new-password", PASSWORD)
    page.click("form.form-grid button[type=submit]")
    page.wait_for_selector("text=maja")
    page.click("button:has-text('Log out')")
    log_in(page, url, "maja", PASSWORD)

    # MOS from its template, opened in the builder: the title changed in the form.
    page.click("text=New study")
    page.click("[data-template=mos] a:has-text('Open in the builder')")
    synced(page)
    assert page.locator(".bf-block").count() == 3
    page.locator(".bf-study [data-key=title]").fill("Naturalness of four voices")
    synced(page)
    assert "title: Naturalness of four voices" in page.input_value("#definition")
    page.click("button:has-text('Check and create')")
    page.wait_for_selector("#media-complete", timeout=120_000)  # avlab made every clip
    page.goto(f"{url}/console/s/mos/")
    assert page.inner_text("h1") == "Naturalness of four voices"

    # Edit in builder: a change in the form is saved as the definition page saves it.
    page.goto(f"{url}/console/s/mos/definition")
    page.click("#edit-in-builder")
    synced(page)
    naturalness = page.locator(".bf-block").first
    own(naturalness, "prompt").fill("How natural is this voice?")
    synced(page)
    page.click("button:has-text('Check and save')")
    page.wait_for_selector("p.notice[role=status]")
    synced(page)
    assert "prompt: How natural is this voice?" in page.input_value("#definition")
    # The YAML side of the same page: a mistake is said in plain words and the form stays as
    # it was; a valid text fills the form (not saved).
    yaml = page.input_value("#definition")
    page.fill("#definition", yaml.replace("title: Naturalness\n", "title: [Naturalness\n", 1))
    page.wait_for_selector("body[data-builder=yaml-bad]")
    assert "is not closed" in page.inner_text("#builder-issues")
    assert own(page.locator(".bf-block").first, "title").input_value() == "Naturalness"
    page.fill("#definition", yaml.replace("title: Naturalness\n", "title: Natural\n", 1))
    synced(page)
    assert own(page.locator(".bf-block").first, "title").input_value() == "Natural"

    # The tutor study, built in the form.
    page.goto(f"{url}/console/new")
    page.click("#open-builder")
    synced(page)
    build_tutor(page)
    text = page.input_value("#definition")
    built = load_definition(text)
    shipped = load_definition((tutor_dir / "experiment.yaml").read_text(encoding="utf-8"))
    # The very trials of the paper's two tests; the exit questions with their ids and types.
    assert list(built.trials) == list(shipped.trials)
    for block in ("identification", "preference"):
        assert built.trials[block] == shipped.trials[block]
    assert [(t.id, t.question.type) for t in built.trials["exit"]] == [
        (t.id, t.question.type) for t in shipped.trials["exit"]
    ]
    assert {c: (k.video, k.audio) for c, k in built.clips.items()} == {
        c: (k.video, k.audio) for c, k in shipped.clips.items()
    }
    assert page.inner_text("#builder-issues") == "No problems: the definition is ready."
    # The files each naming pattern needs, listed beside the form.
    pattern = page.locator("[data-clip='tutor_{situation}_{audio}_{visual}']")
    assert "48 file(s)" in pattern.inner_text()
    pattern.locator("summary").click()
    assert "media/tutor_different_mistake_angry_sad.webm" in pattern.inner_text()

    # The builder photographed at both widths: at 390 px the form is above the YAML, and
    # nothing scrolls sideways.
    for width in (1280, 390):
        page.set_viewport_size({"width": width, "height": 900})
        page.screenshot(path=str(tmp_path / f"builder-{width}.png"), full_page=False)
        page.locator(".bf-block").first.scroll_into_view_if_needed()
        page.screenshot(path=str(tmp_path / f"builder-{width}-block.png"), full_page=False)
        assert page.evaluate("document.documentElement.scrollWidth") <= width
    form_box = page.locator(".builder-form").bounding_box()
    yaml_box = page.locator(".builder-yaml").bounding_box()
    assert form_box and yaml_box and form_box["y"] + form_box["height"] <= yaml_box["y"]
    page.set_viewport_size({"width": 1280, "height": 900})

    page.click("button:has-text('Check and create')")
    page.wait_for_selector("#upload-form")
    assert "clip(s) still lack files" in page.inner_text("main")
    files = sorted((tutor_dir / "media").glob("*.webm"))
    page.wait_for_load_state()  # the upload script listens to the picker once it has run
    page.set_input_files("#files", [str(f) for f in files])
    page.wait_for_selector("#media-complete", timeout=90_000)

    # A pilot: one trial previewed in the participants' runner.
    page.click("nav.tabs >> text=Preview and pilot")
    with page.expect_popup() as popup_info:
        page.locator("details[open] button:has-text('Preview')").first.click()
    preview = popup_info.value
    press_start(preview, keyboard=False)
    preview.wait_for_selector("#begin")
    preview.click("#begin")
    preview.wait_for_selector("button.choice:not([disabled])", timeout=30_000)
    preview.locator("button.choice").first.click()
    preview.wait_for_selector("#complete, #feedback", timeout=30_000)
    preview.close()

    # Recruitment: an open link, answered by a participant.
    page.click("nav.tabs >> text=Recruitment")
    page.click("button:has-text('Open recruitment')")
    page.wait_for_selector("text=Recruitment is open.")
    page.click("button:has-text('Make an open link')")
    open_link = page.inner_text("code.link-url")
    participant = browser.new_context(
        viewport={"width": 1000, "height": 820}, locale="sv-SE", bypass_csp=True
    ).new_page()
    participant.set_default_timeout(20_000)
    consent_and_demographics(participant, open_link, keyboard=False, shots=False)
    press_start(participant, keyboard=False)
    token = re.search(r"/p/([^/?#]+)", participant.url)
    assert token is not None, participant.url
    while participant.get_attribute("body", "data-seq") != "3":
        step(participant, keyboard=False, shots=set(NO_SHOTS))
    wait_saved(participant)
    # 54 items: the practice, 48 trials, 3 pairs, 2 questions; 3 answered in the browser.
    answer_through_api(empty_server, token.group(1), 54 - 3)
    participant.reload()
    participant.wait_for_selector("#complete", timeout=30_000)
    participant.context.close()
    # A second participant through the same link, every item through the API once started,
    # so that the report has listeners to compare.
    second = browser.new_context(locale="sv-SE", bypass_csp=True).new_page()
    second.set_default_timeout(20_000)
    consent_and_demographics(second, open_link, keyboard=False, shots=False)
    press_start(second, keyboard=False)
    second.wait_for_selector("#begin")
    answer_through_api(empty_server, re.search(r"/p/([^/?#]+)", second.url).group(1), 54)
    second.context.close()

    # The report, built from the console, and the export.
    page.click("nav.tabs >> text=Monitor")
    page.wait_for_function(
        "document.querySelector('[data-count=completed]').textContent === '2'", timeout=15_000
    )
    page.click("#report-button")
    page.wait_for_selector("#report-link:not([hidden])", timeout=240_000)
    page.click("nav.tabs >> text=Data")
    export_zip = _download(page, "button:has-text('Download the export')")
    export = _zip(export_zip)
    people = _rows(export, "participants.csv")
    assert [(p["participant"], p["pilot"], p["status"]) for p in people] == [
        ("P0001", "false", "completed"),
        ("P0002", "false", "completed"),
    ]
    answers = _rows(export, "answers.csv")
    assert {(a["block"], a["trial"]) for a in answers} >= {
        ("identification", "correct-happy-sad"),
        ("preference", "angry"),
    }
    assert sum(a["block"] == "identification" for a in answers) == 2 * 48
    assert sum(a["block"] == "preference" for a in answers) == 2 * 3
    assert all(a["response"] for a in answers if a["block"] != "exit")
    # Every file of the export is as its manifest says (rows, sizes, hashes); its definition is
    # the one the builder wrote.
    folder = tmp_path / "export"
    with zipfile.ZipFile(io.BytesIO(export_zip)) as zf:
        zf.extractall(folder)
    (manifest,) = folder.glob("**/manifest.json")
    assert verify_export(manifest.parent) == []
    assert (manifest.parent / "experiment.yaml").read_text(encoding="utf-8") == text
    report = _zip(_download(page, "a:has-text('Download the report')"))
    (html_name,) = [n for n in report if n.endswith("/report.html")]
    html = report[html_name].decode("utf-8")
    # Every section of the paper's two tests and the questionnaire, with its tables.
    for heading in (
        "Participants and exclusions",
        "Confusion matrix",
        "Context bias",
        "Integration models",
        "Mixed-effects models",
        "Preference",
        "Exit questionnaire",
    ):
        assert f">{heading}</h2>" in html, heading
    assert any("confusion" in n for n in report) and any("preference" in n for n in report)
