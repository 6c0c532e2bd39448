"""Problems with known answers, and their measurements: the cantilever strip, the shell
obstacle course, the swinging sheet and its Radau reference, the stress matrix. The accuracy
tests run them small; `make bench` runs them in full and writes the tables (benchmarks/)."""
