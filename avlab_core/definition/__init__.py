"""Experiment definitions: YAML text -> a validated, fully expanded, immutable ``Definition``.

Pure: no Flask, no database, no pandas. One module per step:

- ``schema``: the parts of a definition as written (pydantic models, ``extra="forbid"``, so a
  misspelt key is an error, not a silent default); ``spec``: the whole file, with the block
  schemas of every kind (each kind's own schema is in its module of ``avlab_core.kinds``);
- ``loading``: YAML with line marks -> schema -> expansion -> checks; every problem becomes an
  ``Issue`` naming the field by its path and its line, and all are reported at once;
- ``expansion``: ``{factor}`` templates in ``media`` entries (``for_each``), and each block
  into trials by its kind (``templates``: the template helpers);
- ``checks``: cross-references (clips named by trials, factors named by templates and
  constraints, repeated ids);
- ``model``: the expanded ``Definition`` (clips, trials) that the rest of avlab uses;
- ``builder_form`` (with ``builder_codecs`` and ``builder_yaml``): the console's study builder,
  a definition's data as form fields and back.
"""

from avlab_core.definition.errors import DefinitionError, Issue
from avlab_core.definition.loading import load_definition
from avlab_core.definition.model import Clip, Definition, Trial
from avlab_core.definition.schema import (
    DEFAULT_DEMOGRAPHICS,
    FACTOR_ROLES,
    ID_PATTERN,
    LANGUAGES,
    SLUG_PATTERN,
    AnswerRules,
    Breaks,
    Choice,
    ClipSpec,
    Completion,
    ExclusionRule,
    Factor,
    FactorialSpec,
    FactorRole,
    Option,
    Order,
    Pair,
    ParticipantList,
    Question,
    Requirements,
    ScreenOut,
    Stimulus,
    TimedOut,
    TrialSpec,
)
from avlab_core.definition.spec import BlockSpec, DefinitionSpec
from avlab_core.kinds.forced_choice import ForcedChoiceBlock
from avlab_core.kinds.headphone_check import HeadphoneCheckBlock
from avlab_core.kinds.pairwise import PairwiseBlock
from avlab_core.kinds.question import QuestionnaireBlock

__all__ = [
    "DEFAULT_DEMOGRAPHICS",
    "FACTOR_ROLES",
    "ID_PATTERN",
    "LANGUAGES",
    "SLUG_PATTERN",
    "AnswerRules",
    "BlockSpec",
    "Breaks",
    "Choice",
    "Clip",
    "ClipSpec",
    "Completion",
    "Definition",
    "DefinitionError",
    "DefinitionSpec",
    "ExclusionRule",
    "Factor",
    "FactorialSpec",
    "FactorRole",
    "ForcedChoiceBlock",
    "HeadphoneCheckBlock",
    "Issue",
    "Option",
    "Order",
    "Pair",
    "PairwiseBlock",
    "ParticipantList",
    "Question",
    "QuestionnaireBlock",
    "Requirements",
    "ScreenOut",
    "Stimulus",
    "TimedOut",
    "Trial",
    "TrialSpec",
    "load_definition",
]
