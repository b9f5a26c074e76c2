"""Subcommands of the ``armcal`` command line, one module each."""
