"""Task hooks and families (``families.TASKS`` is the registry; the unseen and variety tasks join it there)."""

from muse_envs.tasks import families  # noqa: F401  (first: the unseen / variety modules import it)
