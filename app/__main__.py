"""Allow ``python -m app`` as a synonym of the ``avlab`` command."""

from app.cli import main

main()
