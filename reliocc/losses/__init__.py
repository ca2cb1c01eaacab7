"""Training losses: ``occupancy`` (L_occ: weighted CE + scene-class affinity), ``uncertainty``
(ReliOcc's L_au / L_ru, HAU, DUL's KL) and ``objective`` (what each online method minimises).
This package file imports nothing: import the modules."""
