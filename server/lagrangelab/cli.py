"""The ``lagrangelab`` command: ``serve`` the app, ``derive`` a model in the terminal, and run a
class: ``instructor add``, ``class create``, ``db upgrade`` (each on the database of ``--data-dir``
or ``--database-url``, the same flags and ``LAGRANGELAB_*`` variables as ``serve``)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import fields
from typing import Any


def _serve(args: argparse.Namespace) -> int:
    """``lagrangelab serve``: settings from flags over ``LAGRANGELAB_*``, then the app under uvicorn."""
    import logging

    import uvicorn

    from lagrangelab.app.config import ENV_PREFIX, Settings

    overrides: dict[str, Any] = {}
    for f in fields(Settings):
        value = getattr(args, f.name, None)
        if value is not None:
            overrides[f.name] = tuple(v for v in value.split(",") if v) if f.name == "cors_origins" else value
    if args.warm_builtins is None and not os.environ.get(ENV_PREFIX + "WARM_BUILTINS"):
        overrides["warm_builtins"] = True  # a served app warms its built-ins unless told not to
    if args.jit_background is None and not os.environ.get(ENV_PREFIX + "JIT_BACKGROUND"):
        overrides["jit_background"] = True  # and compiles long runs' loops beside them
    try:
        settings = Settings.from_env(**overrides)  # the app keeps them: no process-wide settings
    except ValueError as exc:
        print(f"lagrangelab serve: {exc}", file=sys.stderr)
        return 2
    logging.basicConfig(level=settings.log_level.upper(), format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from lagrangelab.api.app import create_app

    uvicorn.run(
        create_app(settings), host=settings.host, port=settings.port, log_level=settings.log_level,
        root_path=settings.root_path, access_log=not settings.log_requests,
        proxy_headers=True, forwarded_allow_ips=args.forwarded_allow_ips, timeout_graceful_shutdown=10,
    )
    return 0


def _add_setting_flags(serve: argparse.ArgumentParser) -> None:
    """One flag per :class:`~.config.Settings` field; unset flags fall back to LAGRANGELAB_*."""
    from lagrangelab.app.config import ENV_PREFIX, Settings, env_name

    for f in fields(Settings):
        flag = "--" + f.name.removesuffix("_s").replace("_", "-")
        help_text = f"{f.metadata.get('help', '')} (env {ENV_PREFIX}{env_name(f)}; default {f.default!r})"
        kind = f.type if isinstance(f.type, str) else f.type.__name__
        if kind == "bool":
            serve.add_argument(flag, dest=f.name, action=argparse.BooleanOptionalAction, default=None, help=help_text)
        else:
            conv = {"int": int, "float": float}.get(kind, str)
            serve.add_argument(flag, dest=f.name, type=conv, default=None, help=help_text)


def _derive(args: argparse.Namespace) -> int:
    """``lagrangelab derive MODEL``: print the derivation of a built-in id or a model JSON file,
    with a service from :func:`~.composition.build_service` (the app's factory)."""
    from lagrangelab.app.composition import build_service
    from lagrangelab.core.errors import ModelError

    service = build_service()
    service.max_answer_bytes = None  # (a local user: the server's limit on one answer's size is not theirs)
    spec: object = args.model
    if args.model.endswith(".json"):
        try:
            with open(args.model, encoding="utf-8") as fh:
                spec = json.load(fh)
        except OSError as exc:
            print(f"error: cannot read {args.model}: {exc.strerror}", file=sys.stderr)
            return 2
        except json.JSONDecodeError as exc:
            print(f"error: {args.model} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})", file=sys.stderr)
            return 2
    try:
        if args.json:
            print(json.dumps(service.derive_json(spec), indent=2))
            return 0
        d = service.derive(spec)
    except ModelError as err:
        print(f"error ({err.code}) at {err.where or 'model'}: {err.message}", file=sys.stderr)
        return 2
    from lagrangelab.core.output.serialize import step_json

    names = d.model.latex_names
    for step in d.steps:
        sj = step_json(step, names)
        print(f"== {sj['title']} [{sj['id']}]")
        print(sj["text"])
        for eq in sj["equations"]:
            if args.latex:
                print("   ", eq["latex"])
            else:
                print("   ", eq["lhs"], "=", _plain(eq["sympy"]))
        print()
    return 0


def _plain(value: object) -> str:
    """A vector or matrix of sympy strings as ``[a, b]`` / ``[[a, b], [c, d]]`` without quotes."""
    if isinstance(value, list):
        return "[" + ", ".join(_plain(v) for v in value) + "]"
    return str(value)


def _import_urdf(args: argparse.Namespace) -> int:
    from lagrangelab.core.errors import ModelError
    from lagrangelab.core.model.model import load_model
    from lagrangelab.core.model.urdf import import_urdf

    try:
        with open(args.file, encoding="utf-8") as fh:
            text = fh.read()
        model, warnings = import_urdf(text, "numeric" if args.numeric else "symbolic", snap=not args.no_snap, wheels=args.wheels)
        load_model(model)
    except OSError as exc:
        print(f"lagrangelab: cannot read {args.file}: {exc.strerror}", file=sys.stderr)
        return 2
    except ModelError as err:
        print(f"lagrangelab: {err.code} at {err.where or 'the file'}: {err.message}", file=sys.stderr)
        return 1
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)
    print(json.dumps(model, indent=2))
    return 0


def _class_settings(args: argparse.Namespace):
    """Settings from ``--data-dir`` / ``--database-url`` over ``LAGRANGELAB_*``."""
    from lagrangelab.app.config import Settings

    return Settings.from_env(data_dir=args.data_dir, database_url=args.database_url)


def _open_database(args: argparse.Namespace):
    """The class database of the flags, migrated; its location goes to standard error."""
    from lagrangelab.classes.database import open_database

    db = open_database(_class_settings(args))
    db.ready()
    print(f"database: {db.describe()}", file=sys.stderr)
    return db


def _class_command(run):
    """Run ``run(args)`` and turn a refusal of the class layer into a message and exit code 1
    (2 for settings the command cannot use)."""

    def wrapped(args: argparse.Namespace) -> int:
        from lagrangelab.classes.errors import ClassError

        try:
            return run(args)
        except ClassError as err:
            print(f"lagrangelab {args.command}: {err.message}", file=sys.stderr)
            return 1
        except ValueError as exc:
            print(f"lagrangelab {args.command}: {exc}", file=sys.stderr)
            return 2

    return wrapped


def _read_password(args: argparse.Namespace) -> str:
    if not args.password_stdin:
        raise ValueError("give the password on standard input with --password-stdin "
                         "(e.g. `printf '%s' \"$PASSWORD\" | lagrangelab instructor add EMAIL --password-stdin`)")
    line = sys.stdin.readline()
    return line[:-1] if line.endswith("\n") else line


@_class_command
def _instructor_add(args: argparse.Namespace) -> int:
    """``lagrangelab instructor add EMAIL --password-stdin``"""
    from lagrangelab.classes.accounts import Accounts

    password = _read_password(args)
    instructor = Accounts(_open_database(args)).add(args.email, password)
    print(f"instructor {instructor.email} added")
    return 0


@_class_command
def _instructor_password(args: argparse.Namespace) -> int:
    """``lagrangelab instructor set-password EMAIL --password-stdin`` (ends their sessions)."""
    from lagrangelab.classes.accounts import Accounts
    from lagrangelab.classes.sessions import INSTRUCTOR, end_sessions

    password = _read_password(args)
    db = _open_database(args)
    instructor = Accounts(db).set_password(args.email, password)
    end_sessions(db, INSTRUCTOR, str(instructor.id))
    print(f"password of {instructor.email} changed; their sessions are closed")
    return 0


@_class_command
def _class_create(args: argparse.Namespace) -> int:
    """``lagrangelab class create TITLE --instructor EMAIL``: the join code is the last line."""
    from lagrangelab.classes.accounts import Accounts
    from lagrangelab.classes.errors import ClassError
    from lagrangelab.classes.roster import Roster

    db = _open_database(args)
    instructor = Accounts(db).find(args.instructor)
    if instructor is None:
        raise ClassError("bad_credentials", f"There is no instructor {args.instructor}; add one with "
                                            "`lagrangelab instructor add EMAIL --password-stdin`.")
    classroom = Roster(db).create_class(instructor.id, args.title)
    print(f"class {classroom.title!r} of {instructor.email}; students join with the code:")
    print(classroom.code)
    return 0


@_class_command
def _class_list(args: argparse.Namespace) -> int:
    """``lagrangelab class list --instructor EMAIL``: code, students, title (one class a line)."""
    from lagrangelab.classes.accounts import Accounts
    from lagrangelab.classes.errors import ClassError
    from lagrangelab.classes.roster import Roster

    db = _open_database(args)
    instructor = Accounts(db).find(args.instructor)
    if instructor is None:
        raise ClassError("bad_credentials", f"There is no instructor {args.instructor}.")
    for classroom, students, _role in Roster(db).classes_of(instructor.id):
        print(f"{classroom.code}  {students:4d} students  {classroom.title}")
    return 0


@_class_command
def _db_upgrade(args: argparse.Namespace) -> int:
    """``lagrangelab db upgrade``: migrate the class database to the newest schema."""
    from lagrangelab.classes.database import open_database

    db = open_database(_class_settings(args))
    revision = db.upgrade()
    print(f"{db.describe()} is at revision {revision}")
    return 0


@_class_command
def _db_copy(args: argparse.Namespace) -> int:
    """``lagrangelab db copy --to URL``: the class database (of the usual flags) into another."""
    from lagrangelab.classes.database import Database

    target = Database(args.to)
    counts = _open_database(args).copy_to(target)
    print(", ".join(f"{n} {table}" for table, n in counts.items()) + f" copied to {target.describe()}")
    return 0


def _add_class_commands(sub: argparse._SubParsersAction) -> None:
    from lagrangelab.app.config import DEFAULT_DATA_DIR

    where = argparse.ArgumentParser(add_help=False)
    where.add_argument("--data-dir", default=None,
                       help=f"the data dir of the server (env LAGRANGELAB_DATA_DIR; default ./{DEFAULT_DATA_DIR})")
    where.add_argument("--database-url", default=None,
                       help="the server's database URL (env LAGRANGELAB_DATABASE_URL; default SQLite in the data dir)")
    secret = argparse.ArgumentParser(add_help=False)
    secret.add_argument("--password-stdin", action="store_true", help="read the password (at least 10 characters) from standard input")

    instructor = sub.add_parser("instructor", help="instructor accounts").add_subparsers(dest="action", required=True)
    add = instructor.add_parser("add", parents=[where, secret], help="add an instructor")
    add.add_argument("email")
    add.set_defaults(func=_instructor_add)
    pw = instructor.add_parser("set-password", parents=[where, secret], help="give an instructor a new password")
    pw.add_argument("email")
    pw.set_defaults(func=_instructor_password)

    klass = sub.add_parser("class", help="classes").add_subparsers(dest="action", required=True)
    create = klass.add_parser("create", parents=[where], help="create a class; prints its join code last")
    create.add_argument("title")
    create.add_argument("--instructor", required=True, metavar="EMAIL", help="the instructor who runs it")
    create.set_defaults(func=_class_create)
    listing = klass.add_parser("list", parents=[where], help="an instructor's classes and their codes")
    listing.add_argument("--instructor", required=True, metavar="EMAIL")
    listing.set_defaults(func=_class_list)

    db = sub.add_parser("db", help="the class database").add_subparsers(dest="action", required=True)
    up = db.add_parser("upgrade", parents=[where], help="migrate the class database to the newest schema")
    up.set_defaults(func=_db_upgrade)
    copy = db.add_parser("copy", parents=[where], help="copy the class database into another, empty one (SQLite to PostgreSQL)")
    copy.add_argument("--to", required=True, metavar="URL", help="e.g. postgresql+psycopg://user:pw@host/db")
    copy.set_defaults(func=_db_copy)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lagrangelab", description="Lagrange Lab: robot dynamics by Euler-Lagrange.")
    sub = parser.add_subparsers(dest="command", required=True)
    serve = sub.add_parser("serve", help="serve the app (API, lessons, 3D scenes)")
    _add_setting_flags(serve)
    serve.add_argument("--forwarded-allow-ips", default="127.0.0.1",
                       help="proxies whose X-Forwarded-* headers are trusted (comma-separated)")
    serve.set_defaults(func=_serve)
    derive = sub.add_parser("derive", help="print the derivation of a built-in model or a model JSON file")
    derive.add_argument("model", help="built-in id (e.g. two_link_arm) or path to a model .json")
    fmt = derive.add_mutually_exclusive_group()
    fmt.add_argument("--latex", action="store_true", help="print equations as LaTeX")
    fmt.add_argument("--json", action="store_true", help="print the whole derivation as JSON")
    derive.set_defaults(func=_derive)
    urdf = sub.add_parser("import-urdf", help="print the tree model of a URDF file (warnings on stderr)")
    urdf.add_argument("file", help="path to a .urdf file")
    urdf.add_argument("--numeric", action="store_true", help="keep the file's numbers instead of named parameters")
    urdf.add_argument("--no-snap", action="store_true", help="keep angles near quarter turns as the file writes them (no snapping to multiples of pi/2)")
    urdf.add_argument("--wheels", choices=("free", "no_slip"), default=None,
                      help="a robot on a planar base joint: the free body driven by F_x, F_y, M_z (default) or the wheels' "
                           "no-slip constraints and torques")
    urdf.set_defaults(func=_import_urdf)
    _add_class_commands(sub)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
