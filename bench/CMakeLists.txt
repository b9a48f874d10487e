# Google Benchmark programs (Release builds); figures go to bench/RESULTS.md.
