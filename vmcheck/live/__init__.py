"""Live controllers (layer 6 beside `removal` and `checks`): the OPC UA recorder, the virtual 840D, the
SINUMERIK Trace XML import, the reconstruction of a coarse recording's exact path, and the watch look-ahead.

It drives `nc` (the virtual controller and the re-run interpret programs) and writes `recording`s, so it
sits above both; `recording` itself stays free of asyncua and of the interpreter. docs/live-recording.md
describes the use; the node ids are in `vmcheck/data/opcua_nodes_840d.toml`. Modules are imported by
name (`vmcheck.live.client`, …): importing the package does not load asyncua.
"""

__all__: list[str] = []
