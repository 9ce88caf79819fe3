"""Test-only helpers shared by tests and benchmarks: synthetic campaigns and a contract bag writer."""
