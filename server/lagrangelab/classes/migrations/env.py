"""Alembic's environment for the class database.

:meth:`lagrangelab.classes.database.Database.upgrade` runs it with its own connection, inside one
transaction (``config.attributes["connection"]``). Run by the ``alembic`` command itself (to
write a new revision: ``alembic -c alembic.ini revision --autogenerate -m "..."`` from the
repository), it connects to ``-x url=...`` or ``$LAGRANGELAB_DATABASE_URL``.
"""

from __future__ import annotations

import os

from alembic import context
from sqlalchemy import create_engine

from lagrangelab.classes.schema import Base


def _run(connection) -> None:
    context.configure(connection=connection, target_metadata=Base.metadata,
                      render_as_batch=connection.dialect.name == "sqlite", compare_type=True)
    with context.begin_transaction():
        context.run_migrations()


connection = context.config.attributes.get("connection")
if connection is not None:
    _run(connection)
else:
    url = context.get_x_argument(as_dictionary=True).get("url") or os.environ.get("LAGRANGELAB_DATABASE_URL")
    if not url:
        raise SystemExit("give the database: alembic -x url=sqlite:///path/lagrangelab.sqlite3 ...")
    with create_engine(url).connect() as conn:
        _run(conn)
        conn.commit()
