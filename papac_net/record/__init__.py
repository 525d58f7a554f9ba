"""Recording every key of a table to MCAP, replaying it and exporting what a run left.

- :mod:`.schemas`: JSON schemas of the contract's payloads and of the Foxglove messages;
- :mod:`.scene`: the table as a ``foxglove.SceneUpdate`` (pure);
- :mod:`.recorder`: the MCAP writer, one channel per key, with loss accounting;
- :mod:`.reader`: reading a recording, a truncated one too;
- :mod:`.node`: ``papac record``; :mod:`.replay`: ``papac replay``;
  :mod:`.export`: ``papac export``; :mod:`.bench`: the recorder's benchmark.
"""
