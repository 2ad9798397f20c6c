"""Benchmarks that print figures: per-stage compute, end-to-end latency, the transport floor."""
