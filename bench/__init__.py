"""Benchmarks (timings live here, never in tests). ``python -m bench.run_all`` runs every ``bench_*`` module."""
