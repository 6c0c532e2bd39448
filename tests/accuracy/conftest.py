"""The accuracy tests run the benchmarks' own scenes and measurements at a small size (the full
sweeps are `make bench`), so the benchmark code is importable here."""

import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[2] / "benchmarks"))
