from isu_bench.cli import main

raise SystemExit(main())
