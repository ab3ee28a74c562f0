"""``muse-bench``: one entry point for the project's benchmark commands.

    muse-bench experts --episodes 50 --out runs/experts.jsonl
    muse-bench perf --steps 300
    muse-bench physics
    muse-bench scene-sensors --seeds 50
    muse-bench render-threads --rounds 3
    muse-bench collect --episodes 300 --noise 0.3 --out data/demos.h5
    muse-bench train --policy musevla --config small --data data/demos.h5 --out runs/musevla
    muse-bench run                      # the main job: shipped checkpoints + references -> Table 1
    muse-bench eval --policies assets/checkpoints/musevla expert --trials 24 --out runs/results.jsonl
    muse-bench table runs/results.jsonl --out results/
    muse-bench training assets/checkpoints    # steps, minutes, final losses of each checkpoint
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"experts": "benchmarks.experts", "perf": "benchmarks.perf", "physics": "benchmarks.sensor_physics",
                "scene-sensors": "benchmarks.scene_sensors", "render-threads": "benchmarks.render_threads",
                "train": "policies.musevla.train",
                "policy-efficiency": "benchmarks.policy_efficiency",
                "collect": "benchmarks.collect", "eval": "benchmarks.harness", "run": "benchmarks.harness:main_job",
                "table": "benchmarks.tables", "export": "benchmarks.export_checkpoints",
                "training": "benchmarks.training_summary"}
    if not argv or argv[0] not in commands:
        print(__doc__)
        raise SystemExit(f"muse-bench: choose a command from {sorted(commands)}")
    import importlib

    module_name, _, func = commands[argv[0]].partition(":")
    fn = getattr(importlib.import_module(module_name), func or "main")
    fn(argv[1:]) if "argv" in fn.__code__.co_varnames else fn()


if __name__ == "__main__":
    main()
