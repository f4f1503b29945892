"""The ``dmp-learning`` command line and what it runs: fitting (``fit``), ``info`` / ``export`` (``analysis``),
``analyse`` / ``compare`` (``plots``), the demo, the launch files' helpers (``launching``) and the benchmarks'
shared code (``experiments``)."""
