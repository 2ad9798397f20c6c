"""Recorded traffic as a source of the pipeline's inputs (readers of recordings)."""
