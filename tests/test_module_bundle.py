"""One module of a page script's whole graph (``api/module_bundle.py``), checked against node's own
ES modules: every module of ``web/js`` goes through the bundler and parses as a module; each
module's export names are those node finds; a graph of every import and export form runs in the
bundle as it runs as separate modules; a form the bundler does not handle is refused, naming the
file and line. The node checks are skipped where node is not installed."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from lagrangelab.api.module_bundle import BundleError, _names, _read, bundle
from lagrangelab.api.routes.pages import module_graph
from lagrangelab.app.resources import web_dir

JS = web_dir() / "js"
MODULES = sorted(p.name for p in JS.glob("*.js"))
NODE = shutil.which("node")
needs_node = pytest.mark.skipif(NODE is None, reason="node is not installed: the browser's ES semantics are checked with it")

#: each module's requests and export names as node's ES module loader finds them (linked, not run:
#: ``Reflect.ownKeys`` of the namespace reads no binding)
NODE_NAMES = """
import vm from "node:vm"; import fs from "node:fs"; import path from "node:path";
const [folder, ...files] = process.argv.slice(2);
const made = new Map();
const load = (name) => {
  if (!made.has(name)) made.set(name, new vm.SourceTextModule(fs.readFileSync(path.join(folder, name), "utf8"), { identifier: name }));
  return made.get(name);
};
const out = {};
for (const name of files) {
  const m = load(name);
  if (m.status === "unlinked") await m.link((spec) => load(spec.replace(/^\\.\\//, "")));
  out[name] = { deps: m.dependencySpecifiers, names: Reflect.ownKeys(m.namespace).filter((k) => typeof k === "string") };
}
console.log(JSON.stringify(out));
"""


def _node(*args: str, cwd: Path | None = None) -> str:
    done = subprocess.run([NODE, *args], capture_output=True, text=True, cwd=cwd, timeout=120)  # type: ignore[list-item]
    assert done.returncode == 0, done.stderr
    return done.stdout


@pytest.mark.parametrize("entry", MODULES)
def test_every_module_of_web_js_goes_through_the_bundler(entry: str, tmp_path: Path) -> None:
    code = bundle(JS, entry)
    assert not re.search(r"^\s*import[\s{*\"']", code, re.M), entry  # every import bound from __bundle
    # each module of the graph (as the unbundled page preloads it) once, and nothing else
    held = re.findall(r"^// ---- (\S+)$", code, re.M)
    assert sorted(held) == sorted({entry, *module_graph(entry)}), entry
    if NODE is not None:  # it parses as a module (a module's own `await` would not, inside its function)
        (tmp_path / "bundle.mjs").write_text(code, encoding="utf-8")
        _node("--check", str(tmp_path / "bundle.mjs"))


@needs_node
def test_each_module_exports_the_names_node_finds(tmp_path: Path) -> None:
    script = tmp_path / "names.mjs"
    script.write_text(NODE_NAMES, encoding="utf-8")
    found = json.loads(_node("--experimental-vm-modules", "--no-warnings", str(script), str(JS), *MODULES))
    modules = {name: _read(JS, name) for name in MODULES}
    for name in MODULES:
        assert sorted(_names(modules, name)) == sorted(found[name]["names"]), name
        assert sorted(f"./{d}" for d in modules[name].deps) == sorted(set(found[name]["deps"])), name


#: a graph with every form the bundler takes; main.js prints what it sees
FORMS = {
    "log.js": 'export const log = [];\nexport function say(x) { log.push(x); }\n',
    "shapes.js": ('import { say } from "./log.js";\nsay("shapes");\nconst area = (r) => 3 * r * r;\n'
                  'function perimeter(r) { return 6 * r; }\nexport {\n  area,\n  perimeter as around,\n};\n'
                  'export default function plus(r) { return r + 1; }\n'
                  'export class Box { constructor(w) { this.w = w; } }\n'
                  'export const counter = { runs: 0 };\ncounter.runs += 1;\n'),
    "expr.js": 'import { say } from "./log.js";\nsay("expr");\nexport default { kind: "expression" };\n',
    "side.js": "import { say } from './log.js';\nimport {} from './log.js'; // (only runs it)\nsay('side');\n",
    "again.js": ('import { counter } from "./shapes.js";\nimport * as shapes from "./shapes.js";\nimport "./side.js";\n'
                 'export { counter as sameCounter };\nexport const viaNamespace = () => shapes.counter;\n'),
    "forward.js": ('export { area as surface, default as plusOne } from "./shapes.js";\nexport * from "./again.js";\n'
                   'export * as everything from "./shapes.js";\n'),
    "ping.js": 'import { pong } from "./pong.js";\nexport function ping(n) { return n <= 0 ? "ping" : pong(n - 1); }\n',
    "pong.js": 'import { ping } from "./ping.js";\nexport function pong(n) { return n <= 0 ? "pong" : ping(n - 1); }\n',
    "async.js": "export async function later(x) { return x * 2; }\nexport function* count() { yield 1; yield 2; }\n",
    "main.js": """import plus, { area, around, Box } from "./shapes.js";
import expr, * as exprNs from "./expr.js";
import { sameCounter, viaNamespace } from "./again.js";
import { surface, plusOne, everything, sameCounter as again2 } from "./forward.js";
import * as forward from "./forward.js";
import { ping } from "./ping.js";
import { later, count } from "./async.js";
import { log } from "./log.js";
const seen = {
  area: area(2), around: around(2), plus: plus(1), box: new Box(3).w, expr, exprKeys: Object.keys(exprNs),
  once: sameCounter.runs, same: viaNamespace() === sameCounter && again2 === sameCounter,
  surface: surface(1), plusOne: plusOne(2), everything: Object.keys(everything), everythingArea: everything.area(1),
  forward: Object.keys(forward), ping: [ping(3), ping(4)], later: await later(4), count: [...count()], log,
  sealed: Object.isSealed(forward) && Object.isSealed(exprNs),
};
console.log(JSON.stringify(seen));
""",
}


@needs_node
def test_every_form_runs_in_the_bundle_as_node_runs_the_modules(tmp_path: Path) -> None:
    for name, text in FORMS.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    (tmp_path / "package.json").write_text('{"type": "module"}', encoding="utf-8")
    (tmp_path / "bundle.mjs").write_text(bundle(tmp_path, "main.js"), encoding="utf-8")
    as_modules = json.loads(_node("main.js", cwd=tmp_path))
    assert as_modules["log"] == ["shapes", "expr", "side"] and as_modules["once"] == 1  # (node's own)
    assert json.loads(_node("bundle.mjs", cwd=tmp_path)) == as_modules


@pytest.mark.parametrize(("text", "why"), [
    ("export let x = 1;\n", "export let"),
    ("export var x = 1;\n", "export var"),
    ("const m = import('./a.js');\n", "dynamic import"),
    ("console.log(import.meta.url);\n", "dynamic import"),
    ("export default function () {}\n", "anonymous default"),
    ("export default class {}\n", "anonymous default"),
    ('import { x } from "../a.js";\n', 'only "./name.js"'),
    ('import { x } from "https://example.org/a.js";\n', 'only "./name.js"'),
    ("export const { a, b } = { a: 1, b: 2 };\n", "destructuring"),
    ('import { "a-b" as c } from "./a.js";\n', "does not handle"),
    ("export { a as b-c };\nconst a = 1;\n", "import/export name"),
    ("const __bundle_x = 1;\n", "bundle's own names"),
    ("export {\n  a,\n} from './a.js' with { type: 'json' };\n", "does not handle"),
])
def test_a_form_it_does_not_handle_is_refused_naming_the_line(text: str, why: str, tmp_path: Path) -> None:
    (tmp_path / "a.js").write_text("export const a = 1;\n", encoding="utf-8")
    (tmp_path / "page.js").write_text('import "./main.js";\n', encoding="utf-8")
    (tmp_path / "main.js").write_text("// a module of the page\n" + text, encoding="utf-8")
    with pytest.raises(BundleError, match=why) as raised:
        bundle(tmp_path, "page.js")
    assert "web/js/main.js:2:" in str(raised.value)
