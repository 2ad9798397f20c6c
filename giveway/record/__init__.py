"""Recordings of a vehicle's streams: MCAP files written from the bus (``giveway record``,
``--record FILE.mcap``), played back onto it (``giveway play``) and compared with the
services' new answers, viewer channels for Foxglove, and the explaining figure of an
episode (``--report DIR``).

Pure: ``channels`` (key -> stream, schemas), ``compare``, ``visual``, ``episode_data``.
The shell: ``writer``, ``recorder``, ``reader``, ``play``, ``figure``, ``report``, ``cli``,
``play_cli``.
"""
