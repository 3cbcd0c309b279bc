"""The record store of a campaign: one small JSON file per finished trial.

Layout of a campaign folder (``validate/<plant>-<scenario>-trials[-calibrated]/``)::

    campaign.json            what the records belong to (the campaign key, below)
    records/<controller>-s<seed>.json   one TrialRecord each

A record is written by the package's one atomic writer (:func:`robustgait.files.write_atomic`:
a temporary file in ``records/``, fsync'ed, renamed into place, the folder fsync'ed): a
record file either exists whole or not at all, so a ``kill -9`` at any moment loses at most
the trials still running and never leaves a partial record. Resuming is automatic: rerunning
the same command loads the records present and runs only the missing (controller, seed)
pairs, so no finished trial is repeated.

The campaign key (hash of the resolved spec without the other scenarios, plant, scenario,
magnitude, model file hash) is written once; a folder whose key differs is refused rather
than mixed (a different spec or magnitude is a different campaign). The number of trials and
the executor are not part of the key: a campaign can be extended with a larger ``--trials``
or resumed on another executor.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from robustgait.errors import UserError
from robustgait.files import write_text_atomic
from robustgait.validation.runner import TrialRecord

__all__ = ["CampaignMismatch", "RecordStore"]


class CampaignMismatch(UserError, RuntimeError):
    """A campaign folder holds records of another campaign (the message names the fix)."""


class RecordStore:
    """Append-only trial records of one campaign, keyed by (controller, seed)."""

    def __init__(self, folder: Path, key: dict[str, Any]) -> None:
        self.folder = Path(folder)
        self.records_dir = self.folder / "records"
        self.key = key
        manifest = self.folder / "campaign.json"
        if manifest.exists():
            old = json.loads(manifest.read_text())
            diff = sorted(k for k in set(old) | set(key) if old.get(k) != key.get(k))
            if diff:
                raise CampaignMismatch(
                    f"{self.folder} holds a campaign with another {', '.join(diff)}; remove the "
                    "folder or pass another --out to start a new campaign"
                )
        else:
            self.records_dir.mkdir(parents=True, exist_ok=True)
            write_text_atomic(manifest, json.dumps(key, sort_keys=True, indent=1))
        self.records_dir.mkdir(parents=True, exist_ok=True)

    def path_of(self, controller: str, seed: int) -> Path:
        return self.records_dir / f"{controller}-s{seed}.json"

    def load(self) -> dict[tuple[str, int], TrialRecord]:
        """Every finished record in the folder (temporary files of a killed run are ignored)."""
        out: dict[tuple[str, int], TrialRecord] = {}
        for p in sorted(self.records_dir.glob("*.json")):
            rec = TrialRecord.from_json(p.read_text())
            out[rec.key] = rec
        return out

    def append(self, rec: TrialRecord) -> bool:
        """Store ``rec`` unless its (controller, seed) is already stored; True if written."""
        path = self.path_of(rec.controller, rec.seed)
        if path.exists():
            return False
        write_text_atomic(path, rec.to_json())
        return True
