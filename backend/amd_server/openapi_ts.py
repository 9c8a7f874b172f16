"""TypeScript types for the studio from the server's OpenAPI document: `python -m amd_server.openapi_ts`.

Prints `web/src/api/types.ts` (one exported type per component schema, plus `Paths`: each operation's path,
method and success type); `npm run gen:api-types` writes it through prettier and `npm test` checks the committed
file equals a fresh one. A small generator of our own rather than openapi-typescript: its 7.x release declares
a peer dependency on typescript ^5, and the studio is on typescript 6. It covers exactly the schema features
pydantic emits for our models (objects, arrays, enums, const, anyOf with null, additionalProperties, $ref).
"""

from __future__ import annotations

import json
import sys
from typing import Any

HEADER = (
    "// Generated from the server's /openapi.json by `npm run gen:api-types` (backend/amd_server/openapi_ts.py).\n"
    "// Do not edit: `npm test` regenerates it and fails if this file differs.\n"
)
REF = "#/components/schemas/"


def ts_type(schema: dict[str, Any]) -> str:
    if "$ref" in schema:
        return str(schema["$ref"]).removeprefix(REF)
    if "const" in schema:
        return json.dumps(schema["const"])
    if "enum" in schema:
        return " | ".join(json.dumps(v) for v in schema["enum"])
    for key in ("anyOf", "oneOf"):
        if key in schema:
            return " | ".join(dict.fromkeys(ts_type(s) for s in schema[key]))
    t = schema.get("type")
    if t == "string":
        return "string"
    if t in ("number", "integer"):
        return "number"
    if t == "boolean":
        return "boolean"
    if t == "null":
        return "null"
    if t == "array":
        inner = ts_type(schema.get("items", {}))
        return f"({inner})[]" if "|" in inner else f"{inner}[]"
    if t == "object" or "properties" in schema:
        return object_type(schema)
    return "unknown"


def object_type(schema: dict[str, Any]) -> str:
    props: dict[str, Any] = schema.get("properties", {})
    required = set(schema.get("required", []))
    extra = schema.get("additionalProperties")
    if not props:
        value = ts_type(extra) if isinstance(extra, dict) else "unknown"
        return f"{{ [key: string]: {value} }}"
    lines = []
    for name, sub in props.items():
        doc = sub.get("description")
        if doc:
            lines.append(f"  /** {doc} */")
        key = name if name.isidentifier() else json.dumps(name)
        lines.append(f"  {key}{'' if name in required else '?'}: {ts_type(sub)};")
    return "{\n" + "\n".join(lines) + "\n}"


def _success(op: dict[str, Any]) -> str:
    for status, response in sorted(op.get("responses", {}).items()):
        if status.startswith("2"):
            for media in response.get("content", {}).values():
                if "schema" in media:
                    return ts_type(media["schema"])
    return "unknown"


def render(doc: dict[str, Any]) -> str:
    out = [HEADER]
    for name, schema in sorted(doc["components"]["schemas"].items()):
        if schema.get("description"):
            out.append(f"/** {schema['description'].splitlines()[0]} */")
        out.append(f"export type {name} = {ts_type(schema)};\n")
    out.append("/** Each operation: `Paths[path][method]` is the type of its 2xx body; errors are `Problem`. */")
    out.append("export type Paths = {")
    for path, ops in doc["paths"].items():
        methods = "; ".join(f"{m}: {_success(op)}" for m, op in ops.items())
        out.append(f"  {json.dumps(path)}: {{ {methods} }};")
    out.append("};\n")
    return "\n".join(out)


def main() -> int:
    from .app import openapi_document

    sys.stdout.write(render(openapi_document()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
