"""One module per ``flowpost`` subcommand; each defines ``add_parser(subparsers)``.

A module here must import nothing heavy at module level: the parser is built from all of them on
every invocation. Raise :class:`flowpost.cli.UsageError` (or any ``ValueError``) for bad input.
"""
