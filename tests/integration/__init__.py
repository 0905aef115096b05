"""Integration tests: real node processes over DDS."""
