"""The live lab: frame sources (live training and play, replay), the viser viewer, its panels."""
