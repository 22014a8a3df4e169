"""The page's message definitions (web/messages.js) match the server's models, as viser checks
its generated TypeScript against its Python messages: every client message the page sends has
exactly the fields of its pydantic model (but ``t``, which connection.js adds), the values the
page sends for enumerated fields are the model's, and every server field the page reads exists
in the server's model. A field renamed on either side fails here. No browser: the table in
messages.js is JSON between two markers."""

from __future__ import annotations

import json
import re
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union

from pydantic import BaseModel

from mtrc.touch.protocol import CLIENT_MESSAGE_TYPES
from mtrc.touch.server_messages import ErrorFrame, State, Welcome

WEB = Path(__file__).resolve().parents[2] / "web"
MARKERS = re.compile(r"/\* messages:begin \*/(.*?)/\* messages:end \*/", re.S)

Table = dict[str, set[str]]


def page_messages() -> dict[str, Any]:
    """web/messages.js's table: ``client``, ``client_values`` and ``server``."""
    found = MARKERS.search((WEB / "messages.js").read_text(encoding="utf-8"))
    assert found, "web/messages.js has no table between /* messages:begin */ and /* messages:end */"
    table: dict[str, Any] = json.loads(found.group(1))
    return table


def server_models() -> tuple[dict[str, type[BaseModel]], dict[str, type[BaseModel]]]:
    """The server's side, in one place (point it at other models here): each client message
    type -> its model, each server frame type -> its model."""
    client: dict[str, type[BaseModel]] = dict(CLIENT_MESSAGE_TYPES)
    server: dict[str, type[BaseModel]] = {"welcome": Welcome, "state": State, "error": ErrorFrame}
    return client, server


def _models_in(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models inside a field's annotation (through lists, tuples, unions, None)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for arg in typing.get_args(annotation) for m in _models_in(arg)]


def _literals_in(annotation: Any) -> set[Any]:
    """The Literal values inside a field's annotation (through Annotated, unions, aliases)."""
    origin = typing.get_origin(annotation)
    if origin is Literal:
        return set(typing.get_args(annotation))
    if origin in (Union, types.UnionType, typing.Annotated) or typing.get_args(annotation):
        return {v for arg in typing.get_args(annotation) for v in _literals_in(arg)}
    value = getattr(annotation, "__value__", None)  # a `type X = ...` alias
    return _literals_in(value) if value is not None else set()


def flatten(roots: dict[str, type[BaseModel]]) -> tuple[Table, dict[str, set[Any]]]:
    """Each model and nested record as ``type`` / ``type.field`` -> its field names, and each
    ``type.field`` -> its Literal values (where it has any)."""
    fields: Table = {}
    values: dict[str, set[Any]] = {}

    def walk(path: str, model: type[BaseModel]) -> None:
        fields[path] = set(model.model_fields) - {"type", "t"}
        for name, info in model.model_fields.items():
            literal = _literals_in(info.annotation)
            if literal:
                values[f"{path}.{name}"] = literal
            for nested in _models_in(info.annotation):
                walk(f"{path}.{name}", nested)

    for name, model in roots.items():
        walk(name, model)
    return fields, values


def test_every_client_message_has_the_models_fields() -> None:
    """Each message the page can send has exactly its model's fields, and the page can send
    every message the server takes."""
    client, _ = server_models()
    fields, _ = flatten(client)
    page = {name: set(f) for name, f in page_messages()["client"].items()}
    assert set(page) == set(fields), "the page's client message types are not the server's"
    for name, sent in page.items():
        assert sent == fields[name], f"{name}: page {sorted(sent)}, server {sorted(fields[name])}"


def test_enumerated_values_the_page_sends_are_the_models() -> None:
    """The amplitude presets and pointer phases in messages.js are the model's values."""
    client, _ = server_models()
    _, values = flatten(client)
    for path, sent in page_messages()["client_values"].items():
        assert path in values, f"{path}: the server's model has no enumerated field there"
        assert set(sent) == values[path], path


def test_every_server_field_the_page_reads_exists() -> None:
    """Each field of welcome, state and error (and their records) the page reads is in the
    server's model."""
    _, server = server_models()
    fields, _ = flatten(server)
    for path, read in page_messages()["server"].items():
        assert path in fields, f"the page reads {path}, which the server does not send"
        assert set(read) <= fields[path], f"{path}: not sent: {set(read) - fields[path]}"


def test_no_other_page_module_writes_a_message() -> None:
    """Message types are built in messages.js only: no other module writes `type: "..."`."""
    writers = [
        path.name
        for path in sorted(WEB.glob("*.js"))
        if path.name != "messages.js"
        and re.search(r"\btype:\s*[\"'`]", path.read_text(encoding="utf-8"))
    ]
    assert writers == []
