"""Checkpoint folders: an exact round trip, every refusal names its file, saves are atomic."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
import torch

from policies import checkpoint as ckpt_mod
from policies.checkpoint import (CheckpointError, assign_tensors, config_from_dict, read_checkpoint,
                                 save_checkpoint)

TOKENIZER = json.dumps({"version": "1.0", "model": {"type": "BPE", "vocab": {"<None>": 0, "a": 1}}})


def _tensors() -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return {
        "enc.weight": torch.randn(4, 3, generator=g),
        "enc.half": torch.randn(5, generator=g).half(),
        "enc.bf16": torch.randn(2, 2, generator=g).bfloat16(),
        "steps": torch.arange(7, dtype=torch.int64),
        "transposed": torch.randn(3, 4, generator=g).t(),  # not contiguous: save must cope
    }


CONFIG = {"hidden": 64, "sensor_input": "grounded_selected", "lr": 3e-4, "sizes": [1, 2, 3], "nested": {"a": None}}
LOG = [{"step": 0, "loss": 1.5}, {"step": 100, "loss": 0.25, "note": "ok"}]


@pytest.fixture
def saved(tmp_path: Path) -> Path:
    return save_checkpoint(tmp_path / "ckpt", "template", CONFIG, _tensors(), tokenizer_json=TOKENIZER,
                           train_log=LOG, data_hash="sha256:abc")


def test_round_trip_is_exact(saved: Path):
    ck = read_checkpoint(saved)
    src = _tensors()
    assert set(ck.tensors) == set(src)
    for k, v in src.items():
        assert ck.tensors[k].dtype == v.dtype, k
        assert ck.tensors[k].shape == v.shape, k
        assert torch.equal(ck.tensors[k], v), k  # bit-identical values
    assert ck.policy == "template"
    assert ck.config == CONFIG
    assert ck.tokenizer_json == TOKENIZER
    assert ck.train_log == LOG
    assert ck.data_hash == "sha256:abc"
    assert ck.folder == saved
    m = json.loads((saved / "config.json").read_text())
    assert m["format"] == "muse-policy" and m["format_version"] == 1
    assert m["files"]["model.safetensors"]["bytes"] == (saved / "model.safetensors").stat().st_size
    assert sorted(p.name for p in saved.iterdir()) == ["config.json", "model.safetensors", "tokenizer.json",
                                                      "train_log.jsonl"]


def test_no_tokenizer_and_empty_log(tmp_path: Path):
    folder = save_checkpoint(tmp_path / "c", "template", {}, {"w": torch.ones(2)})
    ck = read_checkpoint(folder)
    assert ck.tokenizer_json is None and ck.train_log == [] and ck.data_hash is None
    assert not (folder / "tokenizer.json").exists()
    assert (folder / "train_log.jsonl").read_text() == ""


def _edit_config(folder: Path, **changes) -> None:
    m = json.loads((folder / "config.json").read_text())
    m.update(changes)
    (folder / "config.json").write_text(json.dumps(m))


def _truncate(folder: Path) -> None:
    p = folder / "model.safetensors"
    p.write_bytes(p.read_bytes()[:-3])


def _flip(folder: Path) -> None:
    p = folder / "model.safetensors"
    data = bytearray(p.read_bytes())
    data[-5] ^= 0x40
    p.write_bytes(bytes(data))


def _garbage_model_with_matching_hash(folder: Path) -> None:
    """Not a safetensors file but listed with its true size and hash: the parse itself must refuse it."""
    import hashlib

    junk = b"\x10\x00\x00\x00\x00\x00\x00\x00{not a header}xxxx"
    (folder / "model.safetensors").write_bytes(junk)
    m = json.loads((folder / "config.json").read_text())
    m["files"]["model.safetensors"] = {"sha256": hashlib.sha256(junk).hexdigest(), "bytes": len(junk)}
    (folder / "config.json").write_text(json.dumps(m))


def _log_line(folder: Path) -> None:
    with open(folder / "train_log.jsonl", "a") as f:
        f.write('{"step": 200, "loss": 0.1\n')  # a line cut short by a crash


def _unlisted_tokenizer(folder: Path) -> None:
    m = json.loads((folder / "config.json").read_text())
    del m["files"]["tokenizer.json"]
    (folder / "config.json").write_text(json.dumps(m))


def _path_in_files(folder: Path) -> None:
    m = json.loads((folder / "config.json").read_text())
    m["files"]["../../etc/passwd"] = {"sha256": "0" * 64, "bytes": 1}
    (folder / "config.json").write_text(json.dumps(m))


REFUSALS = {
    "truncated model": (_truncate, "model.safetensors", "bytes"),
    "flipped byte": (_flip, "model.safetensors", "sha256"),
    "unparseable safetensors": (_garbage_model_with_matching_hash, "model.safetensors", "not a valid safetensors"),
    "newer format_version": (lambda f: _edit_config(f, format_version=99), "config.json", "newer"),
    "wrong format": (lambda f: _edit_config(f, format="lerobot"), "config.json", "format"),
    "unknown policy": (lambda f: _edit_config(f, policy="no_such_policy"), "config.json", "unknown policy"),
    "config not a dict": (lambda f: _edit_config(f, config=[1, 2]), "config.json", '"config"'),
    "bad data_hash": (lambda f: _edit_config(f, data_hash=5), "config.json", "data_hash"),
    "config.json not JSON": (lambda f: (f / "config.json").write_text('{"format": "muse-'), "config.json",
                             "not valid JSON"),
    "config.json missing keys": (lambda f: (f / "config.json").write_text('{"format": "muse-policy"}'),
                                 "config.json", "missing keys"),
    "config.json missing": (lambda f: (f / "config.json").unlink(), "config.json", "missing"),
    "tokenizer deleted": (lambda f: (f / "tokenizer.json").unlink(), "tokenizer.json", "missing"),
    "tokenizer edited": (lambda f: (f / "tokenizer.json").write_text(TOKENIZER.replace("BPE", "WPC")),
                         "tokenizer.json", "sha256"),
    "tokenizer not listed": (_unlisted_tokenizer, "tokenizer.json", "does not list"),
    "model deleted": (lambda f: (f / "model.safetensors").unlink(), "model.safetensors", "missing"),
    "garbage log line": (_log_line, "train_log.jsonl", "line 3"),
    "log deleted": (lambda f: (f / "train_log.jsonl").unlink(), "train_log.jsonl", "missing"),
    "path in files": (_path_in_files, "config.json", "unknown names"),
}


@pytest.mark.parametrize("case", list(REFUSALS))
def test_refusal_names_the_file(saved: Path, case: str):
    mutate, file, problem = REFUSALS[case]
    mutate(saved)
    with pytest.raises(CheckpointError) as e:
        read_checkpoint(saved)
    msg = str(e.value)
    assert file in msg, msg
    assert problem in msg, msg
    assert isinstance(e.value, ValueError)


def test_missing_or_wrong_folder(tmp_path: Path):
    with pytest.raises(CheckpointError, match="no such folder"):
        read_checkpoint(tmp_path / "nope")
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(CheckpointError, match="not a folder"):
        read_checkpoint(tmp_path / "file.txt")
    with pytest.raises(CheckpointError, match="str or Path"):
        read_checkpoint(42)  # type: ignore[arg-type]


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def test_failed_save_leaves_previous_checkpoint_intact(saved: Path, monkeypatch):
    before = {p.name: p.read_bytes() for p in saved.iterdir()}
    real = ckpt_mod._write_bytes

    def crash_on_config(path: Path, data: bytes) -> None:
        if path.name == "config.json":
            real(path, data[: len(data) // 2])  # half a manifest on disk, then the process "dies"
            raise OSError("disk full")
        real(path, data)

    monkeypatch.setattr(ckpt_mod, "_write_bytes", crash_on_config)
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(saved, "template", {"other": 1}, {"w": torch.zeros(3)}, tokenizer_json=TOKENIZER)
    assert {p.name: p.read_bytes() for p in saved.iterdir()} == before
    assert read_checkpoint(saved).config == CONFIG
    assert _leftovers(saved.parent) == []  # the temporary folder was removed


def test_failed_tensor_write_and_bad_inputs_touch_nothing(saved: Path, monkeypatch):
    before = {p.name: p.read_bytes() for p in saved.iterdir()}
    import safetensors.torch

    def broken(tensors, filename, metadata=None):
        Path(filename).write_bytes(b"partial")
        raise RuntimeError("killed mid-write")

    monkeypatch.setattr(safetensors.torch, "save_file", broken)
    with pytest.raises(RuntimeError, match="killed"):
        save_checkpoint(saved, "template", {}, {"w": torch.zeros(3)})
    monkeypatch.undo()
    with pytest.raises(ValueError, match="JSON-serialisable"):
        save_checkpoint(saved, "template", {"x": object()}, {"w": torch.zeros(3)})
    with pytest.raises(ValueError, match="torch.Tensor"):
        save_checkpoint(saved, "template", {}, {"w": [1.0]})
    with pytest.raises(ValueError, match="tokenizer_json"):
        save_checkpoint(saved, "template", {}, {"w": torch.zeros(3)}, tokenizer_json="{oops")
    assert {p.name: p.read_bytes() for p in saved.iterdir()} == before
    assert _leftovers(saved.parent) == []


def test_save_killed_between_the_renames_keeps_the_old_checkpoint(saved: Path, monkeypatch):
    """The one moment the final name is absent: the old checkpoint is renamed aside, the new one not yet in.
    It stays loadable where it was put, and the loader says where it is."""
    real_rename = os.rename

    def killed(src, dst):
        if Path(src).name.startswith(".ckpt.tmp-"):
            raise KeyboardInterrupt  # the process dies here
        real_rename(src, dst)

    monkeypatch.setattr(ckpt_mod.os, "rename", killed)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(saved, "template", {"v": 2}, {"w": torch.zeros(2)})
    monkeypatch.undo()
    # The rollback put the previous checkpoint back under its name.
    assert read_checkpoint(saved).config == CONFIG and _leftovers(saved.parent) == []
    # Had the process died for real, the old checkpoint would sit aside, and the error would point at it.
    aside = saved.parent / ".ckpt.old-deadbeef"
    os.rename(saved, aside)
    with pytest.raises(CheckpointError, match=r"no such folder \(an interrupted save left .*\.ckpt\.old-deadbeef"):
        read_checkpoint(saved)
    assert read_checkpoint(aside).config == CONFIG


def test_save_replaces_a_checkpoint_completely(saved: Path):
    save_checkpoint(saved, "template", {"v": 2}, {"w": torch.full((2,), 7.0)})
    ck = read_checkpoint(saved)
    assert ck.config == {"v": 2} and ck.tokenizer_json is None  # the old tokenizer.json is gone with it
    assert torch.equal(ck.tensors["w"], torch.full((2,), 7.0))
    assert _leftovers(saved.parent) == []


def test_shared_storage_tensors_save(tmp_path: Path):
    w = torch.randn(3, 3)
    folder = save_checkpoint(tmp_path / "c", "template", {}, {"a": w, "b": w, "row": w[0]})  # tied weights
    ck = read_checkpoint(folder)
    assert torch.equal(ck.tensors["a"], w) and torch.equal(ck.tensors["row"], w[0])


def test_assign_tensors_is_strict_and_names_the_file():
    net = torch.nn.Sequential(torch.nn.Linear(3, 2))
    good = {k: torch.ones_like(v) for k, v in net.state_dict().items()}
    before = {k: v.clone() for k, v in net.state_dict().items()}
    for bad, what in [({"0.weight": good["0.weight"]}, "missing keys"),
                      ({**good, "extra": torch.ones(1)}, "unexpected keys"),
                      ({**good, "0.weight": torch.ones(2, 4)}, "shape mismatches")]:
        with pytest.raises(CheckpointError) as e:
            assign_tensors(net, bad, "runs/x/model.safetensors")
        assert "model.safetensors" in str(e.value) and what in str(e.value)
        for k, v in net.state_dict().items():  # nothing half-assigned
            assert torch.equal(v, before[k])
    assert "0.bias" in str(pytest.raises(CheckpointError, assign_tensors, net, {"0.weight": good["0.weight"]}).value)
    assign_tensors(net, good)
    assert torch.equal(net[0].weight, torch.ones(2, 3))


def test_config_from_dict():
    from dataclasses import dataclass

    @dataclass
    class Cfg:
        hidden: int = 4

        def __post_init__(self):
            if self.hidden < 1:
                raise ValueError(f"hidden must be >= 1, got {self.hidden}")

    assert config_from_dict(Cfg, {"hidden": 8}) == Cfg(8)
    with pytest.raises(CheckpointError, match=r"config.json: unknown Cfg keys \['width'\]"):
        config_from_dict(Cfg, {"width": 3})
    with pytest.raises(CheckpointError, match="config.json: invalid Cfg: hidden must be"):
        config_from_dict(Cfg, {"hidden": 0})


def test_no_pickle_in_the_folder(saved: Path):
    # safetensors: an 8-byte little-endian header length, then a JSON header; nothing torch.load would run.
    data = (saved / "model.safetensors").read_bytes()
    n = int.from_bytes(data[:8], "little")
    json.loads(data[8:8 + n])
    assert not any(p.suffix in (".pt", ".pth", ".pkl", ".bin") for p in saved.iterdir())
    assert os.path.getsize(saved / "model.safetensors") == 8 + n + sum(
        t.numel() * t.element_size() for t in _tensors().values())
