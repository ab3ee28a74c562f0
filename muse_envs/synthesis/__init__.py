"""Data synthesis (paper Sec. 3.4): RGB-only demo episodes -> grounded-sensor-image training episodes.

- :mod:`.dictionary`: modality -> physical states -> keywords, each with its colour from the real colorizer;
- :mod:`.grammar`: instructions with an injected keyword (and two-stage compositions);
- :mod:`.describe`: target descriptions (pluggable generator; rule-based default);
- :mod:`.overlay`: the keyword's colour over the mask, the clone-shift negative;
- :mod:`.pipeline` and ``python -m muse_envs.synthesis``: the streaming, parallel, resumable run.
"""
