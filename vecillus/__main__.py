from vecillus.cli import main

raise SystemExit(main())
