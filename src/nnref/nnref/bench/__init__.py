"""Benchmarks of nnref (issue 8): core, in-process graph, processes; see scripts/bench.sh."""
