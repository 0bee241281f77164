"""JSON Schema (draft 2020-12) of every configuration file kind, from the fields it declares.

``ironbird schema KIND`` writes one, so that an editor can complete and check the TOML files (for
instance Taplo / Even Better TOML, with ``#:schema ./params.schema.json`` on the first line).
The schema states the shape, types, units, ranges and choices of each key; the loaders check more
(cross-key rules, files a file names, ranges that depend on other keys) and remain the authority.
"""

from __future__ import annotations

import importlib
import json

DRAFT = "https://json-schema.org/draft/2020-12/schema"

#: file kind -> module with ``json_schema()``, and what the files are
KINDS = {
    "params": ("ironbird.params.schema", "parameter set (params/sets/*.toml, --params FILE)"),
    "scenario": ("ironbird.scenarios.scenario", "scenario (scenarios/builtin/*.toml)"),
    "rig": ("ironbird.rt.rig", "rig of the real-time executive (rt/rigs/*.toml, --rig FILE)"),
    "icd": ("ironbird.link.icd", "interface control document of the link (--icd FILE)"),
    "campaign": ("ironbird.campaign.spec", "campaign spec (examples/campaigns/*.toml)"),
}


def json_schema(kind: str) -> dict:
    """The complete JSON Schema document of file kind ``kind`` (a key of :data:`KINDS`)."""
    if kind not in KINDS:
        from ironbird.errors import InputError, close_match

        raise InputError(
            "ironbird schema",
            "KIND",
            "unknown file kind",
            value=kind,
            allowed=", ".join(KINDS),
            suggestion=close_match(kind, KINDS),
        )
    module, what = KINDS[kind]
    body = importlib.import_module(module).json_schema()
    return {
        "$schema": DRAFT,
        "$id": f"https://ironbird.invalid/schema/{kind}.schema.json",
        "title": f"ironbird {what}",
        **body,
    }


def dumps(kind: str) -> str:
    """:func:`json_schema` as indented JSON text (ends with a newline)."""
    return json.dumps(json_schema(kind), indent=2) + "\n"
