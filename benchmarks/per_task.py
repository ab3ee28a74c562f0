"""One benchmark row made of single-task checkpoints: one trained model per env ID, all of one variant.

    python -m benchmarks.per_task --out runs/rows/musevla \\
        MuseEnvs/ThermalPickPlace-v0=runs/th/snap_s0 MuseEnvs/AcousticSearch-v0=runs/ac/snap_s0 ...
    muse-bench eval --policies runs/rows/musevla --ids MuseEnvs/ThermalPickPlace-v0 MuseEnvs/AcousticSearch-v0

Why: on this 2-core machine the recipe that completes base tasks (RESULTS.md, issue 28) trains one model per
task (single-task training, as LIBERO's and RLBench's single-task protocols do); the paper trains one
model on every task. A row of Table 1 is then a folder holding a copy of each task's checkpoint and
``per_task.json`` ({"format", "version", "variant", "tasks": {env_id: subfolder}}); the harness loads the
env ID's own checkpoint for every trial, and refuses an env ID the row has no model for (so a multi-stage
task, which needs one model across stages, is never run on it). Every member must be a valid checkpoint
of the same variant and image size; the row's sha256 covers the manifest and every member's config.json
(which holds each file's sha256), so a changed member is refused mid-run like a changed checkpoint.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

PER_TASK_FILE = "per_task.json"
FORMAT = "muse-envs-per-task"
VERSION = 1


class PerTaskError(ValueError):
    """A per-task row folder that cannot be used (named problem)."""


@dataclass(frozen=True)
class PerTaskRow:
    folder: Path
    variant: str
    image_size: int
    tasks: dict[str, Path]  # env ID -> member checkpoint folder
    sha256: str


def manifest_sha(folder: Path) -> tuple[dict, str]:
    """A checkpoint folder's config.json, parsed, and its sha256 (the file lists every other file's sha256,
    so the hash names the whole checkpoint); :class:`policies.checkpoint.CheckpointError` when unreadable."""
    from policies.checkpoint import CONFIG_FILE, CheckpointError

    f = Path(folder) / CONFIG_FILE
    if not f.is_file():
        raise CheckpointError(f"checkpoint {folder}: {CONFIG_FILE} missing; pass a checkpoint folder "
                              "(e.g. assets/checkpoints/musevla), a per-task row or a built-in row")
    data = f.read_bytes()
    try:
        manifest = json.loads(data)
    except json.JSONDecodeError as e:
        raise CheckpointError(f"checkpoint {folder}: {CONFIG_FILE}: not valid JSON ({e})") from None
    return manifest, hashlib.sha256(data).hexdigest()


def checkpoint_info(folder: Path, default_size: int) -> tuple[str, int, str]:
    """(row name, image size, sha256 of config.json) of one checkpoint folder, validated whole (a corrupt
    checkpoint is refused); a MuseVLA checkpoint is named after its variant, a policy that records no image
    size gets ``default_size``."""
    from policies import read_checkpoint

    ck = read_checkpoint(folder)
    _, sha = manifest_sha(folder)
    if ck.policy == "musevla":
        from policies.musevla.config import MuseVLAConfig
        from policies.musevla.policy import variant_name

        cfg = MuseVLAConfig.from_dict(ck.config)
        return variant_name(cfg), cfg.image_size, sha
    return ck.policy, int(ck.config.get("image_size", default_size)), sha


def env_ids_error(ids) -> str:
    """"" when every ID is registered, else the error naming the unknown ones and the known ones."""
    import muse_envs

    unknown = [i for i in ids if i not in muse_envs.ENV_IDS]
    return f"unknown env IDs {unknown}; known: {list(muse_envs.ENV_IDS)}" if unknown else ""


def _subfolder(env_id: str) -> str:
    return env_id.split("/")[-1]


def _manifest(folder: Path) -> tuple[bytes, dict, dict[str, Path]]:
    """``per_task.json``'s bytes, its parsed form and its members (env ID -> folder inside the row), every
    path checked; the members' checkpoints are not read."""
    f = folder / PER_TASK_FILE
    try:
        data = f.read_bytes()
    except OSError as e:
        raise PerTaskError(f"per-task row {folder}: cannot read {PER_TASK_FILE} ({e})") from None
    try:
        man = json.loads(data)
    except json.JSONDecodeError as e:
        raise PerTaskError(f"per-task row {folder}: {PER_TASK_FILE} is not valid JSON ({e})") from None
    if not isinstance(man, dict) or man.get("format") != FORMAT:
        raise PerTaskError(f"per-task row {folder}: {PER_TASK_FILE} is not a {FORMAT!r} manifest")
    if man.get("version") != VERSION:
        raise PerTaskError(f"per-task row {folder}: {PER_TASK_FILE} version {man.get('version')!r}, "
                           f"this code reads {VERSION}")
    tasks = man.get("tasks")
    if not isinstance(tasks, dict) or not tasks:
        raise PerTaskError(f"per-task row {folder}: {PER_TASK_FILE} has no 'tasks' (env ID -> subfolder)")
    if msg := env_ids_error(list(tasks)):
        raise PerTaskError(f"per-task row {folder}: {msg}")
    root = folder.resolve()
    members: dict[str, Path] = {}
    for env_id, sub in sorted(tasks.items()):
        if not isinstance(sub, str) or not sub or Path(sub).is_absolute() or ".." in Path(sub).parts:
            raise PerTaskError(f"per-task row {folder}: {env_id}'s checkpoint {sub!r} must be a subfolder "
                               "named relative to the row (no absolute path, no '..')")
        m = (folder / sub)
        if not m.resolve().is_relative_to(root) or not m.is_dir():
            raise PerTaskError(f"per-task row {folder}: {env_id}'s checkpoint {sub!r} is not a folder inside it")
        members[env_id] = m
    return data, man, members


def _row_sha(data: bytes, shas: dict[str, str]) -> str:
    """The row's sha256: the manifest's bytes, then each member's config.json sha256 (env ID order)."""
    h = hashlib.sha256(data)
    for env_id in sorted(shas):
        h.update(f"{env_id}:{shas[env_id]}".encode())
    return h.hexdigest()


def row_checkpoints(folder: str | Path) -> tuple[dict[str, Path], str]:
    """The row's members and its sha256 from the manifest and the members' config.json alone (no checkpoint
    read whole): what a worker checks before it loads one member, after :func:`read_per_task` validated them
    all."""
    folder = Path(folder)
    data, _, members = _manifest(folder)
    try:
        shas = {k: manifest_sha(m)[1] for k, m in members.items()}
    except ValueError as e:  # CheckpointError: a config.json gone or corrupt
        raise PerTaskError(f"per-task row {folder}: {e}") from None
    return members, _row_sha(data, shas)


def read_per_task(folder: str | Path, default_size: int = 64) -> PerTaskRow:
    """The row in ``folder`` (see the module docstring), every member validated; :class:`PerTaskError` names
    what is wrong."""
    folder = Path(folder)
    data, man, members = _manifest(folder)
    shas = {}
    kinds = set()
    for env_id, m in members.items():
        try:
            variant, size, shas[env_id] = checkpoint_info(m, default_size)
        except (ValueError, OSError) as e:
            raise PerTaskError(f"per-task row {folder}: {env_id}'s checkpoint: {e}") from None
        kinds.add((variant, size))
    if len(kinds) != 1:
        raise PerTaskError(f"per-task row {folder}: its checkpoints are of different variants or image sizes "
                           f"{sorted(kinds)}; a row is one variant")
    (variant, size), = kinds
    if man.get("variant") != variant:
        raise PerTaskError(f"per-task row {folder}: {PER_TASK_FILE} says variant {man.get('variant')!r}, its "
                           f"checkpoints are {variant!r}")
    return PerTaskRow(folder, variant, size, members, _row_sha(data, shas))


def write_per_task(out: str | Path, members: dict[str, str | Path], default_size: int = 64) -> PerTaskRow:
    """Copy each env ID's checkpoint into ``out/<env name>/`` and write the manifest; refuses mixed variants,
    unknown IDs and a non-empty ``out`` before writing anything."""
    out = Path(out)
    if not members:
        raise PerTaskError("a per-task row needs at least one ENV_ID=CHECKPOINT")
    if msg := env_ids_error(list(members)):
        raise PerTaskError(msg)
    kinds = {}
    for env_id, src in members.items():
        src = Path(src)
        if not src.is_dir():
            raise PerTaskError(f"{env_id}: checkpoint {src} is not a folder")
        kinds[env_id] = checkpoint_info(src, default_size)[:2]
    if len(set(kinds.values())) != 1:
        raise PerTaskError(f"checkpoints of different variants or image sizes: {kinds}; a row is one variant")
    if out.exists() and any(out.iterdir()):
        raise PerTaskError(f"{out} exists and is not empty; choose a new folder")
    out.mkdir(parents=True, exist_ok=True)
    for env_id, src in members.items():
        shutil.copytree(src, out / _subfolder(env_id))
    variant = next(iter(kinds.values()))[0]
    man = {"format": FORMAT, "version": VERSION, "variant": variant,
           "tasks": {k: _subfolder(k) for k in sorted(members)}}
    tmp = out / (PER_TASK_FILE + ".tmp")
    tmp.write_text(json.dumps(man, indent=1) + "\n")
    tmp.replace(out / PER_TASK_FILE)
    return read_per_task(out, default_size)


def _member(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"{text!r}: expected ENV_ID=CHECKPOINT_FOLDER")
    k, v = text.split("=", 1)
    return k, v


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m benchmarks.per_task", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, type=Path, help="the row's folder (new or empty)")
    p.add_argument("members", nargs="+", type=_member, metavar="ENV_ID=CHECKPOINT")
    a = p.parse_args(argv)
    members = dict(a.members)
    if len(members) != len(a.members):
        p.error("an env ID is given twice")
    try:
        row = write_per_task(a.out, members)
    except (ValueError, OSError) as e:
        p.error(str(e))
    print(f"wrote {a.out}: {row.variant}, {', '.join(row.tasks)} (sha256 {row.sha256[:12]})")


if __name__ == "__main__":
    main(sys.argv[1:])
