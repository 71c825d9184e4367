"""Seeing a run: the geometry of what is drawn (`viz.scene`), the live and replay browser view
(`viz.rerun_view`, Rerun SDK, optional extra `viewer`) and the MCAP export for Foxglove and
ROS 2 tools (`viz.mcap_export`, Foxglove's JSON schemas in `viz.foxglove_schemas`)."""
