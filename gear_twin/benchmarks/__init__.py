"""Benchmarks of the science core: each module has ``run(repeats: int) -> dict``."""
