"""One module per ``tribots`` subcommand; each has ``register(sub)`` and a ``run(args)``.

A new subcommand is a new module here and one entry in ``COMMANDS``; ``tribots.cli`` builds
the parser from this list. Benchmarks register in :mod:`tribots.commands.bench`.
"""

COMMANDS = (
    "run",
    "eval",
    "train",
    "experiment",
    "bench",
    "presets",
    "sim",
    "keys",
    "conformance",
    "replay",
    "tree",
    "behaviours",
    "scenario",
)
