"""Errors that name the file, channel or field at fault and say what to do."""

from __future__ import annotations

from pathlib import Path


class HhvalidError(Exception):
    """A user-facing error: one line naming *where* (file, field) and *what to do*.

    Parameters
    ----------
    message : what is wrong.
    file : the file at fault, if any.
    field : the manifest field, channel or column at fault, if any.
    hint : what the user should do about it.
    """

    def __init__(self, message: str, *, file: str | Path | None = None, field: str | None = None,
                 hint: str | None = None) -> None:
        self.message = message
        self.file = str(file) if file is not None else None
        self.field = field
        self.hint = hint
        super().__init__(self.one_line())

    def one_line(self) -> str:
        where = []
        if self.file:
            where.append(self.file)
        if self.field:
            where.append(self.field)
        head = ": ".join(where)
        text = f"{head}: {self.message}" if head else self.message
        if self.hint:
            text += f" ({self.hint})"
        return text


class ManifestError(HhvalidError):
    """The campaign manifest is invalid."""


class IngestError(HhvalidError):
    """A raw log cannot be read or decoded."""


class ChannelError(IngestError):
    """A mapped channel is missing, misspelt or has the wrong unit."""


class FuelSheetError(HhvalidError):
    """The fuel sheet is incomplete or inconsistent."""


class VehicleError(HhvalidError):
    """A vehicle file or variant is invalid."""


class CycleError(HhvalidError):
    """A drive-cycle file is invalid."""
