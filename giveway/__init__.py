"""giveway: a yielding (give-way) decision pipeline for autonomous vehicles."""

__version__ = "0.1.0"
