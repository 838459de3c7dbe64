"""The ``mcr`` command line."""
