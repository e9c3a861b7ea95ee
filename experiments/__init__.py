"""Scripts that reproduce the source papers' figures and tables, and the benchmarks."""
