#!/usr/bin/env bash
# `npm run demo`: install what is missing, prepare the corpus, build the studio, serve it on 127.0.0.1:8000.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export PATH="$PWD/.venv/bin:$PATH"
amd prepare
npm run --silent build:web
exec amd serve "$@"
