"""Prediction service: map-aware multi-modal trajectories weighted by a particle filter."""
