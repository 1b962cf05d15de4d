"""``python -m modelfree_py.study``: the command line (``cli``)."""

from .cli import main

if __name__ == "__main__":
    raise SystemExit(main())
