"""Benchmarks behind ``wbwarp bench``: step throughput, bandwidth, and fits end to end."""
