"""ITS analysis, by layer: `analysis` (histograms, cache, policy, navigation; plain numpy),
`view` (Rerun), `nodes` (the analysis and viewer nodes), `app` (the `its` command line and
launcher, the top of the whole system)."""
