"""Subcommands of the ``focalgrid`` CLI, one module each.

Each module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``, and imports nothing heavy at module level, so that
``focalgrid --help`` stays fast.
"""
