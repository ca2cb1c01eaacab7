"""Training and inference engines: ``train`` (the DDP-aware loop), ``infer`` (streamed evaluation,
frozen outputs for calibrators), ``logs`` (per-epoch CSV). This package file imports nothing."""
