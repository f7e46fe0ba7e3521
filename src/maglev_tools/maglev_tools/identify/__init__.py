"""Identification of the rig from the bags of its own runs (docs/identification.md)."""
