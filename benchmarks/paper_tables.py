"""Reproduces the paper's Tables Ia, Ib, II, IIIa and IIIb and writes ``docs/benchmarks.md``.

Run ``python benchmarks/paper_tables.py --help`` (or ``hierplan bench``) for the options; the
method is described in :mod:`hierplan.bench`.
"""

from hierplan.bench import main

if __name__ == "__main__":
    raise SystemExit(main())
