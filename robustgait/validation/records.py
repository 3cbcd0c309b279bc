"""The record store of a campaign: one small JSON file per finished trial.

Layout of a campaign folder (``validate/<plant>-<scenario>-trials[-calibrated]/``)::

    campaign.json            what the records belong to (the campaign key, below)
    records/<controller>-s<seed>.json   one TrialRecord each
    damaged/                 records that did not read (moved aside, their trials rerun)

A record is written by the package's one atomic writer (:func:`robustgait.files.write_atomic`:
a temporary file in ``records/``, fsync'ed, renamed into place, the folder fsync'ed): a
record file either exists whole or not at all, so a ``kill -9`` at any moment loses at most
the trials still running and never leaves a partial record. Resuming is automatic: rerunning
the same command loads the records present and runs only the missing (controller, seed)
pairs, so no finished trial is repeated. A record file that does not read (truncated or
emptied by a disk or a copy, not by the writer) is moved to ``damaged/`` with one warning
line naming it, and its trial runs again: the rerun gives the same outcome bit for bit.

The campaign key (hash of the resolved spec without the other scenarios, plant, scenario,
magnitude, model file hash) is written once; a folder whose key differs is refused rather
than mixed (a different spec or magnitude is a different campaign). A manifest made by an
earlier key formula that hashed more of the spec is re-hashed from the spec it stores
(``rekey``): the same spec on today's fields resumes. The number of trials and
the executor are not part of the key: a campaign can be extended with a larger ``--trials``
or resumed on another executor.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from robustgait.errors import UserError
from robustgait.files import write_text_atomic
from robustgait.spec import first_names, spec_differences
from robustgait.validation.runner import TrialRecord

__all__ = ["CampaignMismatch", "RecordStore"]


class CampaignMismatch(UserError, RuntimeError):
    """A campaign folder holds records of another campaign (the message names the fix)."""


def _no_warning(_msg: str) -> None:
    pass


ABOUT = "about"
"""The manifest entry that explains the key without being part of it: the resolved spec of
the campaign's scenario (``about.spec``), so a refusal can name the fields that differ."""


class RecordStore:
    """Append-only trial records of one campaign, keyed by (controller, seed).

    ``warn`` gets one line per damaged record that :meth:`load` moves aside. ``about`` is
    stored beside the key (:data:`ABOUT`), ``inputs`` the upstream artifacts a campaign in
    another folder needs there (named when a folder of another campaign is refused).
    """

    def __init__(
        self,
        folder: Path,
        key: dict[str, Any],
        warn: Callable[[str], None] = _no_warning,
        about: dict[str, Any] | None = None,
        inputs: tuple[str, ...] = (),
        rekey: Callable[[dict[str, Any]], str] | None = None,
    ) -> None:
        self.folder = Path(folder)
        self.records_dir = self.folder / "records"
        self.damaged_dir = self.folder / "damaged"
        self.key = key
        self.warn = warn
        manifest = self.folder / "campaign.json"
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text())
            except (ValueError, UnicodeDecodeError):
                raise CampaignMismatch(
                    f"{manifest} is damaged, so its records cannot be matched to this campaign; "
                    f"remove the folder {self.folder} (its trials run again)"
                ) from None
            old_about = old.pop(ABOUT, {})
            diff = sorted(k for k in set(old) | set(key) if old.get(k) != key.get(k))
            if diff and self._same_spec_rekeyed(diff, old_about, rekey):
                self._write_manifest(manifest, about)
            elif diff:
                raise CampaignMismatch(self._mismatch(diff, old_about, about or {}, inputs))
        else:
            self.records_dir.mkdir(parents=True, exist_ok=True)
            self._write_manifest(manifest, about)
        self.records_dir.mkdir(parents=True, exist_ok=True)

    def _same_spec_rekeyed(
        self, diff: list[str], old_about: dict[str, Any], rekey: Callable | None
    ) -> bool:
        """True when only the spec hash differs and the stored spec (``about.spec``), hashed
        the way this key is (``rekey``), gives this key's hash: a campaign whose key was made
        by an earlier formula that covered more fields, with the same spec on those this one
        covers."""
        spec = old_about.get("spec")
        return (
            diff == ["spec_sha256"]
            and rekey is not None
            and isinstance(spec, dict)
            and rekey(spec) == self.key["spec_sha256"]
        )

    def _write_manifest(self, manifest: Path, about: dict[str, Any] | None) -> None:
        data = {**self.key, **({ABOUT: about} if about else {})}
        write_text_atomic(manifest, json.dumps(data, sort_keys=True, indent=1))

    def _mismatch(
        self, diff: list[str], old: dict[str, Any], new: dict[str, Any], inputs: tuple[str, ...]
    ) -> str:
        """One line: what differs (the spec fields by name when both manifests tell) and the
        two ways on (remove the folder, or another --out holding copies of ``inputs``)."""
        fields = list(diff)
        if "spec_sha256" in diff and "spec" in old and "spec" in new:
            named = spec_differences(old["spec"], new["spec"])
            if named:
                fields[fields.index("spec_sha256")] = f"spec ({first_names(named)})"
        n = len(list(self.records_dir.glob("*.json")))
        copy = f"copy {', '.join(inputs)} into it" if inputs else "copy the upstream artifacts"
        return (
            f"{self.folder} holds a campaign with another {'; '.join(fields)}; remove the "
            f"folder (its {n} records are lost) or pass --out DIR and {copy}"
        )

    def path_of(self, controller: str, seed: int) -> Path:
        return self.records_dir / f"{controller}-s{seed}.json"

    def load(self) -> dict[tuple[str, int], TrialRecord]:
        """Every finished record in the folder (temporary files of a killed run are ignored)."""
        out: dict[tuple[str, int], TrialRecord] = {}
        for p in sorted(self.records_dir.glob("*.json")):
            try:
                rec = TrialRecord.from_json(p.read_text())
            except (ValueError, TypeError, UnicodeDecodeError) as exc:  # JSON, fields, bytes
                self._set_aside(p, type(exc).__name__)
                continue
            out[rec.key] = rec
        return out

    def _set_aside(self, path: Path, reason: str) -> None:
        """Move a record that does not read to ``damaged/`` (never over an earlier one)."""
        self.damaged_dir.mkdir(parents=True, exist_ok=True)
        dest, n = self.damaged_dir / path.name, 1
        while dest.exists():
            dest, n = self.damaged_dir / f"{path.stem}.{n}{path.suffix}", n + 1
        os.replace(path, dest)
        self.warn(f"warning: damaged record {path} ({reason}) moved to {dest}; its trial runs "
                  "again")  # fmt: skip

    def append(self, rec: TrialRecord, replace: bool = False) -> bool:
        """Store ``rec`` unless its (controller, seed) is already stored (``replace``: a
        record of other weights is); True if written."""
        path = self.path_of(rec.controller, rec.seed)
        if path.exists() and not replace:
            return False
        write_text_atomic(path, rec.to_json())
        return True
