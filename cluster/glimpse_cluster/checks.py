"""Whether an output is complete, decided from the files themselves.

glimpse writes every file to a temporary name (``.NAME.tmp-PID``) and renames it, so a file
under its final name is whole; a task is complete when every file its checks name is there,
readable, and says in its header (EXR) or content (CSV log, JSON) that it is the output the plan
asked for — a reference part of that seed and sample count, a render of that method and seed
whose log reached its ``final`` row. Temporary names are never taken.
"""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import OpenEXR

#: glimpse's temporary names (src/image.rs ``temporary_path``): ``.NAME.tmp-PID``.
TEMPORARY = re.compile(r"^\..+\.tmp-\d+$")


def is_temporary(name: str) -> bool:
    """Whether a file name is one of glimpse's (or this driver's) temporary names."""
    return bool(TEMPORARY.match(name))


def exr_header(path: Path) -> dict:
    """The header of an EXR file (raises if it is not a readable EXR)."""
    return OpenEXR.File(str(path), separate_channels=True, header_only=True).header()


def exr_channels(path: Path) -> dict:
    """Every channel of an EXR as a 2-D float array, by name."""
    f = OpenEXR.File(str(path), separate_channels=True)
    return {name: ch.pixels for name, ch in f.channels().items()}


def exr_size(header: dict) -> tuple[int, int]:
    lo, hi = header["dataWindow"]
    return int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)


def attribute_text(value) -> str:
    """An attribute as glimpse prints it in errors: integers and text as they are."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


@dataclass(frozen=True)
class Check:
    """One file a task must leave, and what it must say.

    kind: ``exr`` (readable in full; ``attrs`` header attributes equal as text, ``size``
    WxH), ``log`` (a render's CSV log whose last row is ``final``), ``csv`` (a CSV with the
    ``columns`` and at least ``rows`` data rows) or ``json`` (parses)."""

    kind: str
    path: str
    attrs: tuple[tuple[str, str], ...] = ()
    size: tuple[int, int] | None = None
    columns: tuple[str, ...] = ()
    rows: int = 0

    def verify(self, root: Path) -> str | None:
        """None when the file is complete, else why not."""
        p = root / self.path
        if not p.is_file():
            return f"{self.path}: missing"
        try:
            if self.kind == "exr":
                # Read in full: a file that is not a whole EXR raises here.
                f = OpenEXR.File(str(p), separate_channels=True)
                header = f.header()
                if not f.channels():
                    return f"{self.path}: no channels"
                if self.size is not None and exr_size(header) != tuple(self.size):
                    w, h = exr_size(header)
                    return f"{self.path}: {w}x{h}, the plan asks for {self.size[0]}x{self.size[1]}"
                for key, want in self.attrs:
                    if key not in header:
                        return f"{self.path}: no `{key}` header attribute"
                    got = attribute_text(header[key])
                    if got != want:
                        return f"{self.path}: {key} is {got}, the plan asks for {want}"
                return None
            if self.kind == "log":
                with p.open(newline="") as fh:
                    rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
                if len(rows) < 2 or rows[0][0].strip() != "step":
                    return f"{self.path}: not a render log with rows"
                if rows[-1][0].strip() != "final":
                    return f"{self.path}: the log has no `final` row (the run did not finish)"
                return None
            if self.kind == "csv":
                with p.open(newline="") as fh:
                    rows = [r for r in csv.reader(fh) if r]
                if not rows:
                    return f"{self.path}: empty"
                header = [c.strip() for c in rows[0]]
                missing = [c for c in self.columns if c not in header]
                if missing:
                    return f"{self.path}: no column {', '.join(missing)}"
                if len(rows) - 1 < self.rows:
                    return f"{self.path}: {len(rows) - 1} rows, expected {self.rows}"
                return None
            if self.kind == "json":
                json.loads(p.read_text())
                return None
        except Exception as e:  # noqa: BLE001 — any unreadable file is incomplete
            return f"{self.path}: unreadable ({type(e).__name__}: {e})"
        raise ValueError(f"unknown check kind {self.kind!r}")


@dataclass(frozen=True)
class Checks:
    items: tuple[Check, ...] = field(default_factory=tuple)

    def verify(self, root: Path) -> str | None:
        """None when every check passes, else the first reason it does not."""
        for c in self.items:
            why = c.verify(root)
            if why is not None:
                return why
        return None


def parts_are_independent(paths: list[Path], seeds: list[int]) -> str | None:
    """Before a combine: the parts' ``referenceSeed`` attributes are distinct and are the
    plan's seeds, one part each. None when they are, else why not."""
    found = []
    for p in paths:
        try:
            found.append(attribute_text(exr_header(p)["referenceSeed"]))
        except Exception as e:  # noqa: BLE001
            return f"{p}: no readable referenceSeed ({type(e).__name__}: {e})"
    seen: dict[str, Path] = {}
    for p, s in zip(paths, found):
        if s in seen:
            return f"{seen[s]} and {p}: the same referenceSeed {s}; a reference never holds one seed twice"
        seen[s] = p
    want = [str(s) for s in seeds]
    if sorted(found) != sorted(want):
        return f"the parts' seeds {'+'.join(found)} are not the plan's {'+'.join(want)}"
    return None
