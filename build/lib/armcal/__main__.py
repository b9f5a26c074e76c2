from armcal.cli import main

raise SystemExit(main())
