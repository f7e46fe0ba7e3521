"""`make bench`: the benchmarks, their table and the machine's own limit beside them."""
