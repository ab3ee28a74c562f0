"""The demonstration file format, re-exported from its home on the bottom floor, :mod:`muse_envs.episodes.demos`.

The format describes recorded env episodes, which the collector and the data synthesis write as well as the
learners read, so it lives under ``muse_envs``; the names below stay importable from here for code written
against ``policies.data``.
"""

from muse_envs.episodes.demos import (  # noqa: F401
    ACTION_DIM, ACTION_KEYS, ATTEMPT_DTYPE, COLLECTOR_VERSION, DESCRIPTION_DTYPE, DESCRIPTION_LEN, EPISODE_ATTRS,
    EXPERT_PLAN, FORMAT, FORMAT_VERSION, HEATMAP_QUANTUM, OBS_KEYS, PLACE_PX, PROPRIO_DIM, SENSOR_HEATMAP,
    SENSOR_IMAGE, SENSOR_TOKENS, SENSORS, TIME_CHUNK, TOKEN_SENSOR, DemoDataError, DemoDataset, DemoWriter,
    EpisodeMeta, chunk_index, data_hash, file_size_report, quantize_heatmap, step_schema)

__all__ = ["ACTION_DIM", "ACTION_KEYS", "ATTEMPT_DTYPE", "COLLECTOR_VERSION", "DESCRIPTION_DTYPE",
           "DESCRIPTION_LEN", "EPISODE_ATTRS", "EXPERT_PLAN", "FORMAT", "FORMAT_VERSION", "HEATMAP_QUANTUM",
           "OBS_KEYS", "PLACE_PX", "PROPRIO_DIM", "SENSOR_HEATMAP", "SENSOR_IMAGE", "SENSOR_TOKENS", "SENSORS",
           "TIME_CHUNK", "TOKEN_SENSOR", "DemoDataError", "DemoDataset", "DemoWriter", "EpisodeMeta", "chunk_index", "data_hash",
           "file_size_report", "quantize_heatmap", "step_schema"]
