"""The benchmarks behind ``tribots bench TARGET``: each a function returning a flat dict of
figures (see :mod:`tribots.cli.bench`)."""
