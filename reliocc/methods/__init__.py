"""Online methods as plug-ins: each is one module holding its settings and what it adds to the network and loss.

A method (``base.Method``) says what sits on the voxel features beside the completion head (a sigma
head, dropout, test-time passes) and which loss terms it adds to L_occ; the network
(``reliocc.models.occnet``) and the objective (``reliocc.losses.objective``) ask it, never test its
type. ``registry`` lists the method modules (``baseline``, ``reliocc``, ``hau``, ``dul``, ``mcd``, and
``lidar``: the LiDAR reference network, whose ``sensor`` is the scan) and builds the params type of
``models.online`` from them; ``references`` holds the two reference
predictors (``empty``, ``prior``) as methods of the same kind that are fitted, not trained.
Adding a method: one module with its dataclass, one line in ``registry.METHODS``, its settings in
``params.yaml`` (``docs/architecture.md``, "How to add"). This package file imports nothing.
"""
