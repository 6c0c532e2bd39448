"""The top of the system: the `its` command line, the process launcher, reference text."""
