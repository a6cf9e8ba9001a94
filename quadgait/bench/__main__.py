"""``python -m quadgait.bench [--quick] [--json]`` (and the benchmark's own subprocesses, ``--child``)."""

from quadgait.bench.report import main

raise SystemExit(main())
