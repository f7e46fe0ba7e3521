"""The live view of the rig in Foxglove: channels, records, sinks, layout, replay."""
