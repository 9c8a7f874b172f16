"""The FastAPI backend of AMD Studio (no torch)."""
