"""visarm's benchmarks: experiments as YAML (``experiments/``), runners here, results in
``results/``; run with ``visarm bench NAME``."""
