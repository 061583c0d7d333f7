"""Lessons assigned to a class with a due time, in a time zone the instructor names.

The due time is given as the instructor reads it on the wall clock of ``time_zone`` (an IANA
name such as ``Europe/Berlin``), stored as naive UTC, and shown back in that zone with its
offset. :meth:`Progress.record <lagrangelab.classes.progress.Progress.record>` marks an
attempt at a lesson's exercise ``late`` when it comes after the lesson's due time.

>>> to_utc("2027-01-15T23:59", "Europe/Berlin")
datetime.datetime(2027, 1, 15, 22, 59)
>>> shown(to_utc("2027-07-01T12:00", "America/New_York"), "America/New_York")
'2027-07-01T12:00:00-04:00'
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any, cast
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from sqlalchemy import CursorResult, delete, select, update

from lagrangelab.classes.database import Database
from lagrangelab.classes.errors import ClassError
from lagrangelab.classes.progress import iso
from lagrangelab.classes.schema import Assignment, Classroom

__all__ = ["Assignments", "shown", "to_utc", "zone"]


def zone(name: object) -> ZoneInfo:
    """The time zone ``name``; ``bad_shape`` (422, ``where: "time_zone"``) naming it if unknown."""
    if isinstance(name, str) and 0 < len(name) <= 64 and ".." not in name and not name.startswith("/"):
        try:
            return ZoneInfo(name)
        except (ZoneInfoNotFoundError, ValueError):
            pass
    raise ClassError("bad_shape", f"'{str(name)[:64]}' is not a time zone; give an IANA name such as "
                                  "Europe/Berlin or America/New_York.", "time_zone")


def to_utc(due: object, time_zone: str) -> datetime:
    """``due`` (ISO 8601 date and time, read in ``time_zone`` unless it carries an offset) as naive UTC."""
    tz = zone(time_zone)
    try:
        when = datetime.fromisoformat(due) if isinstance(due, str) and len(due) <= 40 else None
    except ValueError:
        when = None
    if when is None:
        raise ClassError("bad_shape", "'due' is a date and time such as 2027-01-15T23:59.", "due")
    if when.tzinfo is None:
        when = when.replace(tzinfo=tz)
    return when.astimezone(UTC).replace(tzinfo=None)


def shown(due_utc: datetime, time_zone: str) -> str:
    """A stored due time in its zone, ISO 8601 with the offset."""
    return due_utc.replace(tzinfo=UTC).astimezone(zone(time_zone)).isoformat(timespec="seconds")


class Assignments:
    """The assignments of one database."""

    def __init__(self, db: Database) -> None:
        self.db = db

    def of_class(self, classroom: Classroom) -> list[Assignment]:
        """The class's assignments, earliest due first."""
        with self.db.read() as s:
            return list(s.scalars(select(Assignment).where(Assignment.class_id == classroom.id)
                                  .order_by(Assignment.due_at, Assignment.slug)).all())

    def assign(self, classroom: Classroom, slug: str, due: object, time_zone: object) -> Assignment:
        """Assign (or move the due time of) lesson ``slug``; the caller has checked the slug."""
        zone(time_zone)
        due_at = to_utc(due, str(time_zone))
        with self.db.write() as s:
            row = s.scalars(select(Assignment).where(Assignment.class_id == classroom.id, Assignment.slug == slug)).first()
            if row is None:
                row = Assignment(class_id=classroom.id, slug=slug, due_at=due_at, time_zone=str(time_zone))
                s.add(row)
            else:
                row.due_at, row.time_zone = due_at, str(time_zone)
            s.execute(update(Classroom).where(Classroom.id == classroom.id).values(revision=Classroom.revision + 1))
        return row

    def unassign(self, classroom: Classroom, slug: str) -> bool:
        """Drop the assignment of ``slug`` (False if there was none)."""
        with self.db.write() as s:
            gone = cast("CursorResult[Any]", s.execute(delete(Assignment).where(
                Assignment.class_id == classroom.id, Assignment.slug == slug))).rowcount
            s.execute(update(Classroom).where(Classroom.id == classroom.id).values(revision=Classroom.revision + 1))
        return bool(gone)


def assignment_json(row: Assignment, title: str) -> dict[str, Any]:
    """``{"slug", "title", "due" (in its zone, with offset), "due_utc" (…Z), "time_zone"}``."""
    return {"slug": row.slug, "title": title, "due": shown(row.due_at, row.time_zone), "due_utc": iso(row.due_at),
            "time_zone": row.time_zone}
