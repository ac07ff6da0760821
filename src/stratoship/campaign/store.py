"""The campaign directory: manifest, atomically written parts, and the table they make.

Layout of ``DIR``::

    manifest.json                 what the campaign is (scenario, controllers, runs, seed, ...)
    runs/part-<law>-<chunk>.parquet   one chunk of runs of one law; complete or absent
    trajectories/<law>-<chunk>.nc     decimated trajectories (with --save-trajectories)
    summary.csv, summary.md, plots/   written when every part is present

A part is written to a hidden temporary file in the same directory, flushed to disk and
renamed into place (``os.replace`` is atomic on POSIX), so a killed or failing writer never
leaves a file that looks complete; ``pandas.read_parquet("DIR/runs")`` ignores the hidden
temporaries (pyarrow skips names starting with ``.`` or ``_``). Which chunks are done is
read from the parts present, so a resumed campaign redoes exactly the missing ones.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import pandas as pd

__all__ = [
    "FORMAT",
    "CampaignError",
    "CampaignStore",
    "atomic_write",
]

#: Version of the directory layout, recorded in the manifest.
FORMAT: Final = 1
_MANIFEST: Final = "manifest.json"


class CampaignError(ValueError):
    """A campaign cannot run or resume; the message says why and what to do."""


@contextlib.contextmanager
def atomic_write(path: Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success, move it onto ``path`` atomically.

    The temporary is hidden (its name starts with ``.``), fsync'ed before the rename, and
    removed if the block raises, so ``path`` is either absent or complete.

    Raises
    ------
    CampaignError
        If writing fails (unwritable directory, full disk, ...).
    """
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise CampaignError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


@dataclass(frozen=True)
class CampaignStore:
    """A campaign directory.

    Parameters
    ----------
    root : pathlib.Path
        The campaign directory ``DIR``.
    """

    root: Path

    @property
    def runs_dir(self) -> Path:
        """``DIR/runs``: the Parquet dataset of the per-run table."""
        return self.root / "runs"

    @property
    def trajectories_dir(self) -> Path:
        """``DIR/trajectories``: decimated trajectories, one NetCDF file per part."""
        return self.root / "trajectories"

    @property
    def manifest_path(self) -> Path:
        return self.root / _MANIFEST

    def part_path(self, controller: str, chunk: int) -> Path:
        """The Parquet part of ``chunk`` for ``controller``."""
        return self.runs_dir / f"part-{controller}-{chunk:06d}.parquet"

    def trajectory_path(self, controller: str, chunk: int) -> Path:
        """The trajectory file of ``chunk`` for ``controller``."""
        return self.trajectories_dir / f"{controller}-{chunk:06d}.nc"

    # -- set-up and identity

    def prepare(self, identity: dict[str, Any], chunk_size: int) -> dict[str, Any]:
        """Create or reopen the directory for the campaign ``identity``.

        A new directory gets a manifest; an existing one must hold the same campaign
        (its manifest's identity equal to ``identity``); its recorded chunk size wins.
        Stale temporaries of a killed writer are removed.

        Returns
        -------
        dict
            The manifest.

        Raises
        ------
        CampaignError
            If the directory cannot be created or written, holds a different campaign, or
            holds other files but no manifest.
        """
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise CampaignError(
                f"--out: cannot create directory {str(self.root)!r}: {exc.strerror or exc}"
            ) from None
        if not os.access(self.root, os.W_OK | os.X_OK):
            raise CampaignError(f"--out: directory {str(self.root)!r} is not writable")
        if self.manifest_path.exists():
            manifest = self.read_manifest()
            self._check_identity(manifest, identity)
        else:
            others = [p.name for p in self.root.iterdir() if not p.name.startswith(".")]
            if others:
                raise CampaignError(
                    f"--out: {str(self.root)!r} is not empty and holds no campaign manifest "
                    f"(found {sorted(others)[:3]}); use an empty or new directory"
                )
            manifest = {**identity, "chunk_size": chunk_size, "complete": False}
            self.write_manifest(manifest)
        for folder in (self.runs_dir, self.trajectories_dir):
            try:
                folder.mkdir(exist_ok=True)
            except OSError as exc:
                raise CampaignError(
                    f"--out: cannot create {str(folder)!r}: {exc.strerror or exc}"
                ) from None
            for stale in folder.glob(".*.tmp-*"):
                with contextlib.suppress(OSError):
                    stale.unlink()
        return manifest

    def read_manifest(self) -> dict[str, Any]:
        """The manifest as a dictionary."""
        try:
            data = json.loads(self.manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise CampaignError(
                f"--out: cannot read the campaign manifest {str(self.manifest_path)!r}: {exc}"
            ) from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise CampaignError(
                f"--out: {str(self.manifest_path)!r} is not a stratoship campaign manifest "
                f"of format {FORMAT}"
            )
        return data

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        """Write the manifest atomically."""
        with atomic_write(self.manifest_path) as tmp:
            tmp.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")

    def _check_identity(self, manifest: dict[str, Any], identity: dict[str, Any]) -> None:
        labels = {
            "scenario_sha256": "scenario",
            "controllers": "controllers",
            "runs": "runs",
            "seed": "seed",
            "trajectory_every": "saved trajectories",
        }
        for key, label in labels.items():
            if manifest.get(key) != identity.get(key):
                old, new = manifest.get(key), identity.get(key)
                if key == "scenario_sha256":
                    old = manifest.get("scenario_name")
                    new = f"{identity.get('scenario_name')} (a different definition)"
                raise CampaignError(
                    f"--out: {str(self.root)!r} holds a different campaign ({label} {old!r}, "
                    f"this one {new!r}); use another --out or delete that directory"
                )

    # -- parts

    def done(self, controller: str, chunk: int, *, trajectories: bool) -> bool:
        """True if the part (and its trajectories, if saved) is present."""
        if not self.part_path(controller, chunk).exists():
            return False
        return not trajectories or self.trajectory_path(controller, chunk).exists()

    def write_part(self, controller: str, chunk: int, table: pd.DataFrame) -> None:
        """Write one part atomically."""
        with atomic_write(self.part_path(controller, chunk)) as tmp:
            table.to_parquet(tmp, index=False)

    def write_trajectories(
        self, controller: str, chunk: int, write: Callable[[Path], None]
    ) -> None:
        """Write one trajectory file atomically with ``write(tmp_path)``."""
        with atomic_write(self.trajectory_path(controller, chunk)) as tmp:
            write(tmp)

    def read_table(self, controllers: list[str] | None = None) -> pd.DataFrame:
        """The per-run table: every part, sorted by controller (campaign order) and run."""
        if not any(self.runs_dir.glob("part-*.parquet")):
            raise CampaignError(f"{str(self.runs_dir)!r} holds no parts")
        table = pd.read_parquet(self.runs_dir)
        order = controllers or sorted(table["controller"].unique())
        rank = {name: i for i, name in enumerate(order)}
        table = table.assign(_rank=table["controller"].map(rank))
        table = table.sort_values(["_rank", "run"], kind="stable").drop(columns="_rank")
        return table.reset_index(drop=True)


def scenario_digest(toml_text: str) -> str:
    """SHA-256 of a scenario's canonical TOML text."""
    return hashlib.sha256(toml_text.encode("utf-8")).hexdigest()
