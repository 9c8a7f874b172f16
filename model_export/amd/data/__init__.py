"""Corpus readers and training-data preparation."""
