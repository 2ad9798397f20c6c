"""``giveway up``: placements of routers and services as supervised processes."""
