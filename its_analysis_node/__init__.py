"""ITS analysis: force histograms, the frame cache and the Rerun view."""
