"""``python -m jaxarray.cli``: the ``jaxarray`` console script."""

from . import main

raise SystemExit(main())
