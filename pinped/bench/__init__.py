"""Benchmarks behind `pinped bench`; speed is measured here, never in tests."""
