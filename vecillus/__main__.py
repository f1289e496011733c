"""`python -m vecillus`: the command line (vecillus.cli)."""

from vecillus.cli import main

raise SystemExit(main())
