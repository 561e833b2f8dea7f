"""The `fleet` command line: parses options and calls the runners; no logic of its own."""
