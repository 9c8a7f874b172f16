"""Schemathesis hooks for F1, loaded by `st run` through SCHEMATHESIS_HOOKS.

A generated spec names the loaded model, so that a spec the validator accepts reaches the generator (the
tokenizer, the sampler) instead of stopping at 409 model_mismatch. `model` is a plain string in the schema,
so no negative case is negative through it: replacing it never turns an invalid case into a valid one.
"""

from __future__ import annotations

import os
from typing import Any

import schemathesis

MODEL_VERSION = os.environ["AMD_FUZZ_MODEL_VERSION"]
GENERATE = "/api/generate"


@schemathesis.hook
def map_body(context: Any, body: Any) -> Any:
    operation = context.operation
    if operation is not None and operation.path == GENERATE and isinstance(body, dict):
        if isinstance(body.get("model"), str):
            return {**body, "model": MODEL_VERSION}
    return body
