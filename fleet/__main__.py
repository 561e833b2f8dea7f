"""`python -m fleet`: the `fleet` command."""

from fleet.cli.main import main

if __name__ == "__main__":  # (a tool that imports every module, mkdocstrings' among them, runs nothing)
    main()
