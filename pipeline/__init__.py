"""DVC stages and the ``reliocc`` command line: parse, load params, pick device and paths, call the library."""
