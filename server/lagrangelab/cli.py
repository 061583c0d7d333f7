"""The ``lagrangelab`` command: ``serve`` the app, ``derive`` a model in the terminal."""

from __future__ import annotations

import argparse
import json
import sys


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from .api.app import create_app

    uvicorn.run(create_app(), host=args.host, port=args.port, log_level=args.log_level, root_path=args.root_path)
    return 0


def _derive(args: argparse.Namespace) -> int:
    from .mechanics.errors import ModelError
    from .service import service

    spec: object = args.model
    if args.model.endswith(".json"):
        with open(args.model, encoding="utf-8") as fh:
            spec = json.load(fh)
    try:
        if args.json:
            print(json.dumps(service.derive_json(spec), indent=2))
            return 0
        d = service.derive(spec)
    except ModelError as err:
        print(f"error ({err.code}) at {err.where or 'model'}: {err.message}", file=sys.stderr)
        return 2
    from .mechanics.serialize import step_json

    names = d.model.latex_names
    for step in d.steps:
        sj = step_json(step, names)
        print(f"== {sj['title']} [{sj['id']}]")
        print(sj["text"])
        for eq in sj["equations"]:
            if args.latex:
                print("   ", eq["latex"])
            else:
                print("   ", eq["lhs"], "=", eq["sympy"])
        print()
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lagrangelab", description="Lagrange Lab: robot dynamics by Euler-Lagrange.")
    sub = parser.add_subparsers(dest="command", required=True)
    serve = sub.add_parser("serve", help="serve the app (API, lessons, 3D scenes)")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--root-path", default="", help="path prefix when behind a reverse proxy")
    serve.add_argument("--log-level", default="info")
    serve.set_defaults(func=_serve)
    derive = sub.add_parser("derive", help="print the derivation of a built-in model or a model JSON file")
    derive.add_argument("model", help="built-in id (e.g. two_link_arm) or path to a model .json")
    fmt = derive.add_mutually_exclusive_group()
    fmt.add_argument("--latex", action="store_true", help="print equations as LaTeX")
    fmt.add_argument("--json", action="store_true", help="print the whole derivation as JSON")
    derive.set_defaults(func=_derive)
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
