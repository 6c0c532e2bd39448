"""The analysis core, plain numpy: histograms (thesis 3.3.1, 4.3), the frame cache (3.3.2,
4.3.3), what the histograms show (`policy`), which frame is viewed (`navigation`), and the two
composed for one scene (`session`)."""
