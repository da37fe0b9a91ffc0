"""``python -m tactile_gym`` is the ``tactile-gym`` command."""

from tactile_gym.cli import main

raise SystemExit(main())
