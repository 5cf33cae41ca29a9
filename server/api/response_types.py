"""What the REST API's response models share: the number type that keeps a value as the
handler gave it, and the OpenAPI description of a streamed JSON answer, which no
`response_model` can declare (json_stream.py writes it a piece at a time).

The response models (rig_responses, study_responses, training_responses,
account_responses) only describe what the handlers already return: every key of the
dicts the stores build is declared, in the order the dicts have it, and the routes
serialise with `response_model_exclude_unset=True`, so that a key a dict leaves out (a
driver's optional fields, say) stays out instead of appearing as null.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, WithJsonSchema

# A JSON number as the handler computed it: an int stays an int, a float a float. A
# plain `float` field would turn the 0 of a robot at rest into 0.0 on the wire.
Number = Annotated[int | float, WithJsonSchema({"type": "number"})]


def _inline(node: Any, defs: dict[str, Any]) -> Any:
    if isinstance(node, dict):
        ref = node.get("$ref")
        if isinstance(ref, str) and ref.startswith("#/$defs/"):
            target = _inline(defs[ref.removeprefix("#/$defs/")], defs)
            rest = {k: _inline(v, defs) for k, v in node.items() if k != "$ref"}
            return {**target, **rest}
        return {k: _inline(v, defs) for k, v in node.items() if k != "$defs"}
    if isinstance(node, list):
        return [_inline(item, defs) for item in node]
    return node


def inline_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The model's JSON schema as serialised (`model_json_schema(mode="serialization")`)
    with its `$defs` written in place: a schema under an operation's `content` has no
    `$defs` of its own to point into (the models here are not recursive)."""
    schema = model.model_json_schema(mode="serialization")
    return _inline(schema, schema.get("$defs", {}))


def streamed_json(model: type[BaseModel], description: str) -> dict[int | str, Any]:
    """`responses=` for a route whose 200 is JSON streamed by json_stream.py: the body
    is the document `model` describes."""
    return {200: {"description": description,
                  "content": {"application/json": {"schema": inline_schema(model)}}}}
