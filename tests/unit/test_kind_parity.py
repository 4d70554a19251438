"""The Python and JavaScript sides of the trial kinds, and of the face, list the same things.

The JS modules are imported by Node (no DOM is needed to import them), so what is compared is
what the browser would get, not a pattern match on the source.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import typing

from avlab_core import export_contract
from avlab_core.definition import schema
from avlab_core.definition.loading import _BLOCK_TAGS
from avlab_core.kinds import KINDS
from synthesis.fap import FAP_NAMES
from tests.conftest import ROOT

KINDS_DIR = ROOT / "static" / "js" / "kinds"
NOT_A_KIND = {"common.js"}


def node_json(script: str) -> typing.Any:
    """Run an ES module snippet with Node in the repository root; return what it prints."""
    node = shutil.which("node")
    assert node, "node is missing: scripts/test-services.sh installs it"
    out = subprocess.run(
        [node, "--input-type=module", "-e", script],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    return json.loads(out.stdout)


def test_every_kind_has_one_js_module_named_as_in_python():
    files = sorted(p.name for p in KINDS_DIR.glob("*.js") if p.name not in NOT_A_KIND)
    names = node_json(
        "const out = {};"
        f"for (const f of {json.dumps(files)}) {{"
        "  const m = await import('./static/js/kinds/' + f);"
        "  out[f] = {name: m.name, present: typeof m.present, block: typeof m.presentBlock};"
        "}"
        "console.log(JSON.stringify(out));"
    )
    assert {v["name"] for v in names.values()} == set(KINDS)
    for filename, module in names.items():
        assert filename == f"{module['name']}.js"
        assert "function" in (module["present"], module["block"]), filename


def test_the_runner_registers_every_kind_under_its_name():
    # runner.js runs the study when imported, so its registry is read from its source: the
    # list of modules it registers, each imported from ./kinds/<name>.js.
    source = (ROOT / "static" / "js" / "runner.js").read_text(encoding="utf-8")
    registry = source.split("export const KIND_MODULES = [", 1)[1].split("]", 1)[0]
    imported = {}
    for line in source.splitlines():
        if line.startswith("import * as ") and "./kinds/" in line:
            alias = line.split()[3]
            imported[alias] = line.split("./kinds/", 1)[1].split(".js", 1)[0]
    registered = {imported[a.strip()] for a in registry.split(",") if a.strip()}
    assert registered == set(KINDS)


def test_the_contract_the_schema_and_the_loader_name_the_same_kinds():
    assert set(export_contract.ANSWER_KINDS) == set(KINDS)
    block_kinds = {
        typing.get_args(member.model_fields["kind"].annotation)[0]
        for member in typing.get_args(typing.get_args(schema.BlockSpec)[0])
    }
    assert block_kinds == {k.block_kind for k in KINDS.values()}
    assert set(_BLOCK_TAGS) == block_kinds
    assert set(export_contract.CHECK_KINDS) <= set(KINDS)


def test_the_face_in_the_browser_has_the_synthesis_face_parameters():
    names = node_json(
        "const m = await import('./static/js/talking_head.js');"
        "console.log(JSON.stringify(m.FAP_NAMES));"
    )
    assert tuple(names) == FAP_NAMES
