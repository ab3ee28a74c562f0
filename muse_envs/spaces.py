"""The instruction's observation space, and how vector envs carry it between processes.

``obs["instruction"]`` is a plain ``str`` in an :class:`InstructionText` space, a ``gymnasium.spaces.Text``
subclass that behaves exactly like ``Text`` everywhere (sampling, ``contains``, ``check_env``, sync vector
envs, flattening) except in one place: reading a batch out of ``AsyncVectorEnv``'s shared memory.

Why: ``AsyncVectorEnv(..., shared_memory=True)`` (its default, and ``make_vec(..., "async")``'s) reads its
shared buffers once, when it is built, and relies on the result being numpy *views* that later writes show
through. For ``Text`` gymnasium 1.4.0 decodes the buffer into a tuple of ``str`` at that moment, so every
later batch repeats the empty buffer's decoding ("aaaa..."; gymnasium issue #1164). The workers' writes do
arrive (the characters go through the buffer as int32 indices into the charset); only the decoding is
frozen. :class:`LiveTextBatch` decodes when read instead, and ``deepcopy`` (what ``AsyncVectorEnv`` returns
by default, ``copy=True``) turns it into the plain ``tuple[str, ...]`` that a ``SyncVectorEnv`` returns.

The hook is gymnasium's own extension point (``read_from_shared_memory`` is a ``functools.singledispatch``
function) registered for this subclass only; plain ``Text`` spaces elsewhere in a program are untouched.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.spaces import Text
from gymnasium.vector.utils import read_from_shared_memory


class InstructionText(Text):
    """``Text`` whose batches read live out of ``AsyncVectorEnv`` shared memory (module docstring)."""


class LiveTextBatch(Sequence):
    """The ``n`` strings held in a ``Text`` shared-memory buffer, decoded at every access.

    A read-only sequence of ``str``; ``copy.deepcopy`` and ``tuple()`` give a plain tuple of the strings
    as they are now.
    """

    def __init__(self, space: Text, codes: np.ndarray) -> None:
        self._codes = codes  # (n, max_length) int32 view of the shared buffer: charset indices, pad = len
        self._chars = np.array(space.character_list + ("",), dtype=object)  # index -> character, pad -> ""

    def _decode(self, row: np.ndarray) -> str:
        return "".join(self._chars[np.minimum(row, len(self._chars) - 1)])

    def __len__(self) -> int:
        return len(self._codes)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return tuple(self._decode(r) for r in self._codes[i])
        return self._decode(self._codes[i])

    def __deepcopy__(self, memo: dict) -> tuple[str, ...]:
        return tuple(self)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, (tuple, LiveTextBatch)) and tuple(self) == tuple(other)

    __hash__ = None  # mutable: it shows whatever the workers wrote last

    def __repr__(self) -> str:
        return repr(tuple(self))


@read_from_shared_memory.register(InstructionText)
def _read_instruction_text(space: InstructionText, shared_memory: Any, n: int = 1) -> LiveTextBatch:
    codes = np.frombuffer(shared_memory.get_obj(), dtype=np.int32).reshape((n, space.max_length))
    return LiveTextBatch(space, codes)
