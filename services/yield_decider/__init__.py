"""Yield decider: yield-area discovery, VOI filters and the TTC collision check (paper 4.1-4.3)."""
