"""ITS analysis, by layer: `analysis` (histograms, cache, policy, navigation; plain numpy),
`view` (Rerun), `nodes` (the analysis and viewer nodes), `data` (recordings as tables and arrays:
`its_analysis_node.Recording`, `its export`), `app` (the `its` command line and launcher, the top
of the whole system)."""


def __getattr__(name: str):
    if name == "Recording":  # imported when asked for: the package's import stays light
        from .data.recording import Recording

        return Recording
    raise AttributeError(f"module 'its_analysis_node' has no attribute {name!r}")
