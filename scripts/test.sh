#!/usr/bin/env bash
# `npm test`: every check of the project, in the order a failure is cheapest to find.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --for-tests
export PATH="$PWD/.venv/bin:$PATH"

step() { printf '\n== %s\n' "$*"; }

step "ruff"; ruff check . && ruff format --check .
step "mypy"; mypy
step "amd prepare (cached by input and code hash)"; amd prepare
step "golden vectors (regenerated, must equal the committed ones)"
amd vectors --out testdata
if ! git diff --quiet -- testdata || [ -n "$(git ls-files --others --exclude-standard testdata)" ]; then
  git status --short testdata
  echo "testdata/ differs from the committed vectors: the contract changed; commit the new vectors" >&2
  exit 1
fi
step "OpenAPI -> web/src/api/types.ts (regenerated, must equal the committed file)"; bash scripts/api-types.sh --check
step "tsc, eslint, prettier"; npm run --silent lint:ts
step "pytest"; pytest -q
step "dependency audit (S9; a source that does not answer is SKIPPED, not a pass)"; python scripts/dependency_audit.py
step "tiny model for vitest and playwright (python -m amd.tiny_model; e2e serves it)"
rm -rf .cache/tiny-model && python -m amd.tiny_model .cache/tiny-model >/dev/null
step "vitest"; npm run --silent test:vitest
step "build studio"; npm run --silent build:web
step "playwright"; npm run --silent test:e2e
echo; echo "npm test: all checks passed"
