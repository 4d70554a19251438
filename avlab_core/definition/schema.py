"""The parts of a definition as written: pydantic models with ``extra="forbid"``.

A misspelt key is an error, not a silent default. These models check what one field or one
block can check on its own; cross-references are checked in ``checks``. Each block kind's own
schema is in its module of ``avlab_core.kinds``; the whole file (``DefinitionSpec``) is in
``spec``, which gathers the kinds' block schemas."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    field_validator,
    model_validator,
)

from avlab_core.definition.errors import duplicates
from avlab_core.viewing_distance import MAX_REPETITIONS, MAX_VIDEO_DEG

SLUG_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,62}$"
# Letters and digits of any script (\w is Unicode in both pydantic's Rust engine and re).
ID_PATTERN = r"^[^\W_][\w.-]{0,127}$"
LANGUAGES = ("en", "sv")

Ident = Annotated[str, Field(pattern=ID_PATTERN)]


class Model(BaseModel):
    """Base of every schema model: a misspelt key is an error, and parsed specs are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


# --- questions (demographics and questionnaire blocks) ------------------------------------


class Option(Model):
    """One option of a ``choice`` question."""

    id: Ident
    label: str


class Question(Model):
    """A question: demographic, or one item of a questionnaire block."""

    id: Ident
    type: Literal["yes_no", "scale", "text", "number", "choice"]
    text: str
    required: bool = True
    options: tuple[Option, ...] = ()
    min: float | None = None
    max: float | None = None
    min_label: str | None = None
    max_label: str | None = None

    def problems(self) -> Iterator[tuple[tuple[Any, ...], str]]:
        """Yield (relative path, message) for settings that do not fit the question type."""
        if self.type == "choice" and len(self.options) < 2:
            yield ("options",), "a choice question needs at least 2 options"
        if self.type != "choice" and self.options:
            yield ("options",), f"options are only for type choice, not {self.type}"
        if self.type == "scale" and (self.min is None or self.max is None):
            yield ("min" if self.min is None else "max",), "a scale question needs min and max"
        if self.min is not None and self.max is not None and self.min >= self.max:
            yield ("max",), f"max ({self.max:g}) must be greater than min ({self.min:g})"
        if self.type == "scale":
            # A scale's answers are its whole points, so fractional bounds leave no valid answer
            # at the ends (and none at all for e.g. 1.2..1.8).
            for name in ("min", "max"):
                bound = getattr(self, name)
                if bound is not None and bound != int(bound):
                    yield (name,), f"a scale's {name} must be a whole number, not {bound:g}"
        yield from duplicates([o.id for o in self.options], ("options",), "option id")


DEFAULT_DEMOGRAPHICS: tuple[Question, ...] = (
    Question(id="age", type="number", text="Age", min=1, max=120),
    Question(
        id="gender",
        type="choice",
        text="Gender",
        options=(
            Option(id="female", label="Female"),
            Option(id="male", label="Male"),
            Option(id="other", label="Other"),
            Option(id="no_answer", label="Prefer not to say"),
        ),
    ),
    Question(id="native_language", type="text", text="Native language"),
)


# --- factors, media ------------------------------------------------------------------------


# What a factor carries, for the analysis (README "Writing a definition", "Factor roles"):
# ``audio`` / ``visual``: the emotion (or other judged category) shown in that channel, its
# levels named like the choices they should be answered with; ``context``: the situation the
# target is judged in; ``speaker`` / ``nuisance``: a factor the answers are broken down by but
# that carries no category to recognise (who speaks, which sentence, which talking head).
FactorRole = Literal["audio", "visual", "context", "speaker", "nuisance"]
FACTOR_ROLES: tuple[str, ...] = get_args(FactorRole)


class Factor(Model):
    """A factor of the design and its levels; ``role`` tells the analysis what it carries."""

    role: FactorRole | None = None
    levels: tuple[Ident, ...] = Field(min_length=1)


class SpeakSpec(Model):
    """A talking-head clip avlab makes at import (eSpeak NG voice + the shipped face model).

    ``intensity`` is the expression's strength in percent (0 = the neutral face speaking,
    100 = the emotion's full model), so a study can vary it clip by clip.
    """

    text: str = Field(min_length=1)
    emotion: str = "neutral"
    intensity: Annotated[float, Field(ge=0, le=100)] = 100.0
    voice: str | None = None  # eSpeak NG voice variant, e.g. f3
    seed: Annotated[int, Field(ge=0)] = 0  # blinks, gaze and head motion


# The degradations a ``say`` clip can have (``synthesis.speech_clip`` applies them): none, a
# low-pass at <hz>, Opus at <kbps>, white noise at <snr> dB (``m`` for minus).
SAY_PROCESS_PATTERN = r"^(none|lowpass_(\d+)|opus_(\d+)|noise_(m?\d+))$"


class SaySpec(Model):
    """An audio-only speech clip avlab makes at import: an eSpeak NG sentence, degraded or not.

    ``process``: ``none``, ``lowpass_<hz>`` (e.g. ``lowpass_3500``, the MUSHRA low anchor),
    ``opus_<kbps>`` (a low-bit-rate codec) or ``noise_<snr>`` (white noise at that SNR in dB,
    ``noise_m5`` for -5 dB); it may be a template such as ``"{system}"``.
    """

    text: str = Field(min_length=1)
    voice: str = "en"  # an eSpeak NG language voice
    variant: str | None = None  # one of its variants, e.g. f3
    process: str = "none"


class ClipSpec(Model):
    """A clip of the library as written: files, optionally templated over factors, or a clip
    avlab makes at import (``speak``: a talking head; ``say``: speech audio)."""

    video: str | None = None
    audio: str | None = None
    track: str | None = None
    speak: SpeakSpec | None = None
    say: SaySpec | None = None
    for_each: tuple[str, ...] = ()

    def problems(self) -> Iterator[tuple[tuple[Any, ...], str]]:
        """Yield (relative path, message) when the file combination is not a clip type."""
        files = (self.video, self.audio, self.track)
        made = [name for name in ("speak", "say") if getattr(self, name) is not None]
        if len(made) > 1:
            yield ("say",), "a clip is made from `speak` or from `say`, not both"
            return
        if made:
            if any(f is not None for f in files):
                yield (made[0],), f"a `{made[0]}` clip is made at import: give it no files"
            return
        if self.track is not None and (self.audio is None or self.video is not None):
            yield ("track",), "a talking-head clip needs `track` and `audio` and no `video`"
        if self.track is None and self.video is None and self.audio is None:
            yield (
                (),
                (
                    "a clip needs `video`, `audio`, `video` + `audio`, `track` + `audio`, "
                    "`speak` or `say`"
                ),
            )


# --- trials ----------------------------------------------------------------------------------


class TrialSpec(Model):
    """A trial listed one by one: its id, factor levels and the clips it plays."""

    id: Ident
    levels: dict[str, str] = Field(default_factory=dict)
    context: tuple[str, ...] = ()
    target: str
    # A catch (attention) trial: the choice id a participant who attends must give.
    catch: Ident | None = None


class CatchSpec(TrialSpec):
    """A catch trial of a block's ``catch`` list, placed among its trials by ``order``.

    Written like a listed catch trial (``{id, target, catch}``), so one name per concept: a
    hand-listed catch trial moves into the list unchanged. Here ``catch`` is required.
    """

    catch: Ident


class FactorialSpec(Model):
    """Trials built as the full factorial of the named factors, from templates."""

    factorial: tuple[str, ...] = Field(min_length=1)
    id: str
    context: tuple[str, ...] = ()
    target: str


class Order(Model):
    """How a block's trials are ordered for each participant."""

    shuffle: bool = True
    max_run: dict[str, Annotated[int, Field(ge=1)]] = Field(default_factory=dict)


class AnswerRules(Model):
    """When answering is allowed, how often a clip may be replayed, and an optional limit."""

    allowed: Literal["after_target", "any_time"] = "after_target"
    replays: Annotated[int, Field(ge=0)] = 0
    time_limit_s: Annotated[float, Field(gt=0)] | None = None


class Breaks(Model):
    """A pause screen after every ``every`` test trials of a block (its time is not in any RT)."""

    every: Annotated[int, Field(ge=1)]


class Choice(Model):
    """One response option of a forced-choice block."""

    id: Ident
    label: str
    key: Annotated[str, Field(min_length=1, max_length=1)] | None = None


class BlockBase(Model):
    """What every block has: its id, an optional title and instructions."""

    id: Ident
    title: str | None = None
    instructions: str | None = None


def _trials_form(value: Any) -> str:
    return "factorial" if isinstance(value, Mapping | FactorialSpec) else "listed"


# The two forms of ``trials`` are told apart by what was written (a mapping or a list), so a
# mistake is reported against that form only, not against both members of the union.
TrialsSpec = Annotated[
    Annotated[FactorialSpec, Tag("factorial")] | Annotated[tuple[TrialSpec, ...], Tag("listed")],
    Discriminator(_trials_form),
]


class Stimulus(Model):
    """One side of a pair: the clips it plays and the condition it stands for."""

    id: Ident
    condition: str
    levels: dict[str, str] = Field(default_factory=dict)
    context: tuple[str, ...] = ()
    target: str


class Pair(Model):
    """Two stimuli compared in one pairwise trial."""

    id: Ident
    levels: dict[str, str] = Field(default_factory=dict)
    stimuli: tuple[Stimulus, Stimulus]


class ExclusionRule(Model):
    """A rule of the study's ``exclusions``: its name and its parameters, as written.

    The rules and their parameters' bounds are in ``avlab_core.exclusions`` (and the kinds'
    own rules); the definition's checks refuse an unknown rule or a parameter out of bounds.
    """

    model_config = ConfigDict(extra="allow", frozen=True)

    rule: str

    @field_validator("rule")
    @classmethod
    def _known(cls, name: str) -> str:
        from avlab_core.exclusions import unknown_rule  # the registry imports the kinds

        problem = unknown_rule(name)
        if problem:
            raise ValueError(problem)
        return name

    @property
    def params(self) -> dict[str, Any]:
        """Return the parameters written beside ``rule`` (``{max: 2}`` -> ``{"max": 2}``)."""
        return dict(self.model_extra or {})


class ParticipantList(Model):
    """A between-participant list: the blocks its participants run."""

    id: Ident
    blocks: tuple[str, ...] = ()


class Completion(Model):
    """What the completion page shows; ``code`` is for recruiting services."""

    message: str | None = None
    code: str | None = None
    redirect_url: Annotated[str, Field(pattern=r"^https?://")] | None = None


class ScreenOut(Model):
    """What a participant who does not meet a requirement or fails the hearing check sees."""

    message: str | None = None
    code: str | None = None
    redirect_url: Annotated[str, Field(pattern=r"^https?://")] | None = None


class TimedOut(Model):
    """What a participant whose session passed ``requirements.time_limit_minutes`` sees."""

    message: str | None = None
    code: str | None = None
    redirect_url: Annotated[str, Field(pattern=r"^https?://")] | None = None


# A session longer than a day is no time limit but a mistake (minutes taken for seconds).
MAX_TIME_LIMIT_MINUTES = 24 * 60


class Viewport(Model):
    """A minimum size of the browser window, in CSS pixels."""

    width: Annotated[int, Field(ge=1)] = 1
    height: Annotated[int, Field(ge=1)] = 1


class ViewingDistance(Model):
    """The viewing-distance estimate before the first trial (``avlab_core.viewing_distance``):
    ``card`` measures the screen (pixels per mm), ``blind_spot`` then the distance."""

    method: Literal["card", "blind_spot"] = "blind_spot"
    repetitions: Annotated[int, Field(ge=1, le=MAX_REPETITIONS)] = 5  # blind-spot sweeps
    # The width of the area clips play in (video, talking head), in degrees of visual angle
    # at the measured distance; None leaves it to the page's layout.
    video_width_deg: Annotated[float, Field(gt=0, le=MAX_VIDEO_DEG)] | None = None

    @model_validator(mode="after")
    def _blind_spot_options(self) -> ViewingDistance:
        if "repetitions" in self.model_fields_set and self.method != "blind_spot":
            raise ValueError("repetitions are the blind-spot sweeps: they need method blind_spot")
        if self.video_width_deg is not None and self.method != "blind_spot":
            raise ValueError(
                "video_width_deg needs the viewing distance: it needs method blind_spot"
            )
        return self


class Requirements(Model):
    """What the participant's screen and device must offer (checked in the browser at start),
    and how long a session may last (checked on the server from its start)."""

    fullscreen: bool = False
    min_viewport: Viewport | None = None
    devices: tuple[Literal["desktop", "phone", "tablet"], ...] = ("desktop", "phone", "tablet")
    audio_output: bool = True
    # Minutes from the session's start (``started_at``) after which answers are refused and
    # the session is ``timed_out``; None for no limit.
    time_limit_minutes: int | None = None
    show_time_left: bool = False  # the runner shows the minutes left (only with a limit)
    # The download speed the study's clips need, measured before the first trial on one of
    # them; below it the runner warns (the participant may go on) or refuses (try again).
    min_mbps: Annotated[float, Field(gt=0, le=1000)] | None = None
    slow_connection: Literal["warn", "refuse"] = "warn"
    # Measured before the first trial when the study sizes or reports stimuli in visual angle.
    viewing_distance: ViewingDistance | None = None

    @field_validator("time_limit_minutes", mode="before")
    @classmethod
    def _sensible_limit(cls, value: Any) -> Any:
        # Said here rather than by Field(ge=, le=) so the message names the field and its unit.
        if value is None:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError("time_limit_minutes must be a whole number of minutes")
        if not 1 <= value <= MAX_TIME_LIMIT_MINUTES:
            raise ValueError(
                f"time_limit_minutes must be between 1 and {MAX_TIME_LIMIT_MINUTES} "
                f"(a day), not {value}"
            )
        return value

    @model_validator(mode="after")
    def _time_left_needs_limit(self) -> Requirements:
        if self.show_time_left and self.time_limit_minutes is None:
            raise ValueError("show_time_left needs time_limit_minutes")
        if "slow_connection" in self.model_fields_set and self.min_mbps is None:
            raise ValueError("slow_connection needs min_mbps")
        return self
