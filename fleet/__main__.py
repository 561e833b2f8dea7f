"""`python -m fleet`: the `fleet` command."""

from fleet.cli.main import main

main()
