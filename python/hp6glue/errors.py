"""The one exception hierarchy of hp6glue.

Every error hp6glue raises on purpose derives from :class:`Hp6glueError`. Bad user input is an
:class:`InputError`, which is also a :class:`ValueError` and names the file, line, column or field.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

__all__ = [
    "Hp6glueError",
    "InputError",
    "UnreachableError",
    "ValidationError",
    "TransferError",
]


class Hp6glueError(Exception):
    """Base class of every error raised by hp6glue."""


class InputError(Hp6glueError, ValueError):
    """Bad input from a file or a user: the message names where (file, line, column or field).

    Parameters
    ----------
    message : str
        What is wrong.
    path : str or os.PathLike, optional
        The file the input came from.
    line : int, optional
        1-based line number (or record number for binary files).
    column : int, optional
        1-based column.
    field : str, optional
        The field, key or column name.
    """

    def __init__(
        self,
        message: str,
        *,
        path: Any = None,
        line: int | None = None,
        column: int | None = None,
        field: str | None = None,
    ) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        self.line = line
        self.column = column
        self.field = field
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.path is not None:
            loc = self.path
            if self.line is not None:
                loc += f":{self.line}"
                if self.column is not None:
                    loc += f":{self.column}"
            where.append(loc)
        elif self.line is not None:
            where.append(f"line {self.line}")
        if self.field is not None:
            where.append(f"field '{self.field}'")
        return f"{', '.join(where)}: {self.message}" if where else self.message


class UnreachableError(Hp6glueError):
    """A pose or path the robot cannot reach; the message names the pose (index or waypoint)."""


class ValidationError(Hp6glueError):
    """A program failed one or more checks.

    Parameters
    ----------
    message : str
        Summary of the failure.
    checks : sequence, optional
        The failing checks (objects with at least ``name``, ``passed`` and ``margin``).
    """

    def __init__(self, message: str, checks: Sequence[Any] = ()) -> None:
        self.checks = list(checks)
        super().__init__(message)


class TransferError(Hp6glueError):
    """Moving a job to or from a controller failed; the message names host, job and step."""
