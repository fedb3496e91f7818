"""Pictures of a verification run: the Rerun timeline (`.rrd`) and the PNG figures of the report directory.

Layer 7 (design.md §2): reads the pipeline's results (axis stream, setup, tool path, stock grids, deviation,
findings) and never computes a verdict. The only importer of rerun; matplotlib is imported only by
`vmcheck.viz.pictures`. Import the modules themselves (`vmcheck.viz.writer`, `vmcheck.viz.pictures`,
`vmcheck.viz.viewer`): this package imports nothing, so `vmcheck verify` without `--rerun` never loads rerun.

Entity paths and timelines of the recording: docs/timeline.md.
"""

__all__: list[str] = []
