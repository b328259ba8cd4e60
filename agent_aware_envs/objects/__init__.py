"""Articulated objects: procedural generators, PartNet-Mobility models, the simulator builder and the object model."""
