"""Developer tools (not installed): ``python -m tools.dvc_deps`` writes or checks the DVC stages' code deps,
``python -m tools.layers`` measures the layers (file circles, package loops, arrows into the command line)."""
