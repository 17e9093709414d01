"""Benchmarks of Passage: the paper's tables side by side with OMPL's planners, and the scripts around them.

`bench.harness` checks a sweep and runs its tasks (locally, or on Ray through
`bench.ray_backend`); `bench.rates` measures the raw collision-query rates;
`bench.stats`, `bench.tables`, `bench.ompl_log` and `bench.results` turn the
rows into the outputs. ``passage bench`` is the command line.
"""
