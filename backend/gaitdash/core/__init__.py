"""The method as pure numpy/scipy functions: no I/O, no web, no database."""
