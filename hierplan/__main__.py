"""``python -m hierplan``: the same as the ``hierplan`` command."""

from hierplan.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
