"""``python -m predgait``: the command line (:mod:`predgait.cli`)."""
from .cli import main

raise SystemExit(main())
