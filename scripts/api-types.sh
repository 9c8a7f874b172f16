#!/usr/bin/env bash
# The studio's API types from the server's OpenAPI document: --write regenerates web/src/api/types.ts,
# --check fails when the committed file differs from a fresh one (run by `npm test`).
set -euo pipefail
cd "$(dirname "$0")/.."
out=web/src/api/types.ts
fresh="$(.venv/bin/python -m amd_server.openapi_ts | npx prettier --stdin-filepath "$out")"
case "${1:-}" in
  --write) printf '%s\n' "$fresh" > "$out"; echo "wrote $out" ;;
  --check)
    if ! diff -u "$out" <(printf '%s\n' "$fresh"); then
      echo "$out differs from the server's OpenAPI: run \`npm run gen:api-types\` and commit it" >&2
      exit 1
    fi ;;
  *) echo "usage: $0 --write | --check" >&2; exit 2 ;;
esac
