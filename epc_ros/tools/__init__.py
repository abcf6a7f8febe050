"""Command-line tools behind the `epc-ros` command; each subcommand is its own module."""
