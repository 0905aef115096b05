"""visarm_bringup — the process supervisor and the ``visarm`` command line."""
