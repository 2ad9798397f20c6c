"""Builders of synthetic inputs for tests and benchmarks: scenes, object lists, maps.

Nothing here runs in a service; tests, benchmarks and the fuzzers import it."""
