"""The ``animtool`` command line: a thin layer over the library."""
