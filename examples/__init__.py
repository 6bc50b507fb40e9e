"""User plug-ins for skyflock, one of each kind: run by the test suite through the CLI."""
