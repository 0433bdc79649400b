"""Subcommands of the ``exort`` CLI, one module each (see ``exort.cli``)."""
