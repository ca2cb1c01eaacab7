"""Offline calibration of a frozen occupancy network: TempS, DiriS, MetaC, DeptS and ReliOcc's
uncertainty-aware calibration with its ablations. See docs/calibration.md.

Modules (this package file imports nothing): ``config`` (every method's settings and the fit
settings), ``protocol`` (the ``Calibrator`` interface), ``fitting`` (the shared AdamW loop),
``registry`` (method name -> class), ``files`` (save/load), ``scores`` (entropy, NLL,
diagnostics), and one module per method: ``temps``, ``diris``, ``metac``, ``depts``,
``uncertainty_aware``. Fitting every requested method on one frozen pass of a network over the
calib split is the engine's (``reliocc.engine.calibration``), which sits above this package.
"""
