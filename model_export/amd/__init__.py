"""AMD Studio: autoregressive motion diffusion on real mocap (Python reference of the contract)."""

import os

# onnxruntime 1.32 starts its telemetry with the first session unless told not to (it does so by itself only
# where it sees CI): it writes a session file (".ses") into TMPDIR, which must stay empty in the server
# (RELIABILITY.md U12), and nothing here reports anywhere. Every onnxruntime import of ours is inside this package.
os.environ.setdefault("ORT_DISABLE_TELEMETRY", "1")
