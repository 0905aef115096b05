"""Unit tests: the core alone, without DDS."""
