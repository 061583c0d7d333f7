"""One module of a page script's whole ``web/js`` graph, for ``bench/page.py --bundle`` (a probe, not
served by the app).

Each imported module becomes a function run once, in the order the browser evaluates them
(depth first, a module after its imports), whose exports are kept in ``__mod[name]``; its
``import { a, b as c } from "./x.js"`` becomes ``const { a, b: c } = __mod["x.js"]`` and
``import * as x`` the object itself. An import that closes a cycle (``recursion_block.js`` ↔
``blocks.js``) is bound after every module has run, which is when a module of this graph first
calls into the other (as a live ES binding would be by then). The entry module stays at the top
level (it may ``await``). It relies on what ``web/js`` does: only declarations are exported
(``export function|const|class``), imports are ``from "./x.js"`` at the top of a file.
"""

from __future__ import annotations

import re
from pathlib import Path

IMPORT = re.compile(r'^import\s+(?:\{([^}]*)\}|\*\s+as\s+([\w$]+))\s+from\s+"\./([\w-]+\.js)";?[ \t]*$', re.M)
EXPORT = re.compile(r"^export\s+(?:async\s+)?(?:function\*?|const|let|class)\s+([\w$]+)", re.M)


def bundle(js: Path, entry: str) -> str:
    """``entry`` (a file of ``js``) with every module it imports, directly or not, as one module."""
    order: list[str] = []
    state: dict[str, str] = {}
    late: set[tuple[str, str]] = set()

    def visit(name: str) -> None:
        state[name] = "open"
        for m in IMPORT.finditer((js / name).read_text(encoding="utf-8")):
            dep = m.group(3)
            if state.get(dep) == "open":
                late.add((name, dep))
            elif dep not in state:
                visit(dep)
        state[name] = "done"
        order.append(name)

    def imports_as_code(name: str, m: re.Match) -> str:
        names, star, dep = m.groups()
        ref = f"__mod[{dep!r}]"
        if star:
            return f"const {star} = {ref};"
        parts = [p.strip() for p in names.split(",") if p.strip()]
        pattern = ", ".join(p.replace(" as ", ": ") for p in parts)
        if (name, dep) in late:
            local = ", ".join(p.split(" as ")[-1].strip() for p in parts)
            return f"let {local}; __late.push(() => ({{ {pattern} }} = {ref}));"
        return f"const {{ {pattern} }} = {ref};"

    visit(entry)
    out = ["const __mod = {}; const __late = [];"]
    for name in order:
        body = IMPORT.sub(lambda m, name=name: imports_as_code(name, m), (js / name).read_text(encoding="utf-8"))
        exported = EXPORT.findall(body)
        body = re.sub(r"^export\s+", "", body, flags=re.M)
        if name == entry:
            out += ["__late.forEach((bind) => bind());", body]
        else:
            out.append(f"__mod[{name!r}] = (() => {{\n{body}\nreturn {{ {', '.join(exported)} }};\n}})();")
    return "\n".join(out)
