"""MuseVLA and its baselines as one model class with switches (see :mod:`policies.musevla.config`)."""
