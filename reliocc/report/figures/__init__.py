"""The report's figures, one module per family; each writes one PNG and returns its path (or None)."""
