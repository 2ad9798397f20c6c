"""Recordings of a vehicle's streams: MCAP files written from the bus (``giveway record``,
``--record FILE.mcap``), played back onto it (``giveway play``) and compared with the
services' new answers. Pure parts: ``channels`` (key -> stream, schemas), ``compare``;
the shell: ``recorder``, ``writer``, ``reader``, ``play``, and the two CLIs."""
