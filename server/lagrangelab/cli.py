"""The ``lagrangelab`` command: ``serve`` the app, ``derive`` a model in the terminal."""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import fields


def _serve(args: argparse.Namespace) -> int:
    """``lagrangelab serve``: settings from flags over ``LAGRANGELAB_*``, then the app under uvicorn."""
    import logging

    import uvicorn

    from lagrangelab.app.config import ENV_PREFIX, Settings, configure

    overrides = {}
    for f in fields(Settings):
        value = getattr(args, f.name, None)
        if value is not None:
            overrides[f.name] = tuple(v for v in value.split(",") if v) if f.name == "cors_origins" else value
    if args.warm_builtins is None and not os.environ.get(ENV_PREFIX + "WARM_BUILTINS"):
        overrides["warm_builtins"] = True  # a served app warms its built-ins unless told not to
    try:
        settings = configure(Settings.from_env(), **overrides)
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
        model, warnings = import_urdf(text, "numeric" if args.numeric else "symbolic")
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
    urdf.set_defaults(func=_import_urdf)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
