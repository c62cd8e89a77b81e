"""The ``gridmap`` command line: click commands that parse options, call the library, report."""
