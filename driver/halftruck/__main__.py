from halftruck.cli import main

raise SystemExit(main())
