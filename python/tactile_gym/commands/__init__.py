"""Sub-commands of the ``tactile-gym`` CLI; each module has ``add_parser(subparsers)`` and
``run(args) -> int``."""
