"""A page script's whole module graph (``web/js``) as one module: the page fetches one file, not
fifteen (issue 22: the modules' requests queued ahead of KaTeX's on the browser's six connections).

:func:`bundle` puts every module the entry imports, directly or not, in the order a browser
evaluates them (depth first, a module after the modules it asks for, in the order it asks), each
as a function run once whose own scope keeps its names (no two modules' names can clash), its
namespace kept in ``__bundle["x.js"]``:

* ``import { a, b as c, default as d } from "./x.js"`` becomes ``const { a, b: c, default: d } =
  __bundle["x.js"];``, ``import d from``, ``import d, {…} from`` likewise; ``import * as ns`` the
  namespace itself; ``import "./x.js"`` only runs it;
* ``export function|async function|function*|class|const f`` drop ``export``; ``export { a, b as
  c }``, ``export default f`` (a named function or class) and ``export default <expression>``
  name what the namespace returns; ``export { a as b } from``, ``export * from`` and ``export *
  as ns from`` forward another module's namespace;
* the namespace is frozen, its properties getters (a ``namespace.x`` is read when used, as an ES
  module's is), and an import that closes a cycle (``recursion_block.js`` → ``blocks.js`` while
  ``blocks.js`` imports it) is bound right after the module it names has run (its names are
  ``let``: used before then, in that module's top-level code, they are ``undefined``, where an
  ES module would have a hoisted function).

The entry module stays at the bundle's top level (it may ``await``; its own exports stay ES
exports), unless a module it imports imports it (then it is a function like the others and
the bundle exports nothing). Whatever this does not handle raises :class:`BundleError` naming the file and line:
``export let`` and ``export var`` (a binding another module sees change: an import here is a
copy), a dynamic ``import()``, ``import.meta``, an anonymous default function or class, a
module outside ``web/js``'s own folder, a re-export from the entry at the top level, a module naming ``__bundle…`` (the bundle's own names) and any other ``import``/``export``
statement. ``tests/test_module_bundle.py`` runs every module of ``web/js`` through it and
checks, with node where it is installed, every export name against the browser's own parse.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["BundleError", "bundle"]

_SPEC = r"""["'](?P<spec>[^"'\n]*)["']"""
_END = r"[ \t]*;?(?=[ \t]*(?://.*)?$)"  #: a statement's end: nothing after it on its line but a comment
_IMPORT = re.compile(r"^[ \t]*import\b(?![ \t]*[(.])(?P<clause>[^;\"']*?)" + _SPEC + _END, re.M)
_CLAUSE = re.compile(r"^\s*(?:(?P<default>[\w$]+)\s*(?:,|$))?\s*(?:\{(?P<names>[^}]*)\}|\*\s*as\s+(?P<star>[\w$]+))?\s*$")
_EXPORT_FROM = re.compile(r"^[ \t]*export\s*(?:\*\s*(?:as\s+(?P<ns>[\w$]+)\s*)?|\{(?P<names>[^}]*)\}\s*)from\s*"
                          + _SPEC + _END, re.M)
_EXPORT_LIST = re.compile(r"^[ \t]*export\s*\{(?P<names>[^}]*)\}(?!\s*from\b)[ \t]*;?", re.M)
_EXPORT_DEFAULT = re.compile(r"^[ \t]*export\s+default\s+(?:(?P<decl>(?:async\s+)?function\b\s*\*?\s*|class\b\s*)"
                             r"(?P<name>[\w$]+)?)?", re.M)
_EXPORT_DECL = re.compile(r"^[ \t]*export\s+(?P<kind>(?:async\s+)?function\b\s*\*?|class\b|const\b|let\b|var\b)"
                          r"\s*(?P<name>[\w$]+)?", re.M)
_LEFT = re.compile(r"^[ \t]*(?:import|export)(?=[\s{*\"'])", re.M)
_DYNAMIC = re.compile(r"\bimport\s*\(|\bimport\s*\.\s*meta\b")
_NAME = re.compile(r"^[\w$]+$")
_LOCAL_SPEC = re.compile(r"^\./([\w.-]+\.js)$")
DEFAULT_LOCAL = "__bundle_default"


class BundleError(ValueError):
    """A module uses a form :func:`bundle` does not handle (the message names file and line)."""


@dataclass
class _Module:
    """One module's statements, read once: what it asks for and what it exports."""

    name: str
    text: str
    deps: list[str] = field(default_factory=list)  #: the modules it asks for, in order, once each
    local: dict[str, str] = field(default_factory=dict)  #: exported name → its own local name
    forwarded: dict[str, tuple[str, str]] = field(default_factory=dict)  #: name → (module, its name or "*")
    star: list[str] = field(default_factory=list)  #: modules whose every name it exports too

    def fail(self, at: int, why: str) -> BundleError:
        return BundleError(f"web/js/{self.name}:{self.text.count(chr(10), 0, at) + 1}: {why}")

    def dep(self, match: re.Match) -> str:
        spec = match.group("spec")
        local = _LOCAL_SPEC.match(spec)
        if not local:
            raise self.fail(match.start(), f'imports "{spec}": only "./name.js" of web/js itself is bundled')
        if local.group(1) not in self.deps:
            self.deps.append(local.group(1))
        return local.group(1)


def _pairs(m: _Module, at: int, names: str) -> list[tuple[str, str]]:
    """``a, b as c`` → ``[("a", "a"), ("b", "c")]``: each name before and after ``as``."""
    out = []
    for part in (p.strip() for p in names.split(",")):
        if not part:
            continue
        words = part.split()
        if len(words) == 1 and _NAME.match(words[0]):
            out.append((words[0], words[0]))
        elif len(words) == 3 and words[1] == "as" and _NAME.match(words[0]) and _NAME.match(words[2]):
            out.append((words[0], words[2]))
        else:
            raise m.fail(at, f"cannot bundle the import/export name {part!r}")
    return out


def _read(folder: Path, name: str) -> _Module:
    """The module ``name`` of ``folder`` with its requests and exports found (nothing rewritten)."""
    path = folder / name
    if not path.is_file():
        raise BundleError(f"web/js/{name}: no such module")
    m = _Module(name, path.read_text(encoding="utf-8"))
    for bad in (_DYNAMIC.search(m.text), re.search(r"__bundle", m.text)):
        if bad:
            raise m.fail(bad.start(), f"{bad.group(0)!r} is not bundled (a dynamic import, import.meta or the bundle's own names)")
    for match in sorted([*_IMPORT.finditer(m.text), *_EXPORT_FROM.finditer(m.text)], key=lambda x: x.start()):
        dep = m.dep(match)
        if match.re is _EXPORT_FROM:
            if match.group("names") is None and match.group("ns") is None:
                m.star.append(dep)
            elif match.group("ns"):
                m.forwarded[match.group("ns")] = (dep, "*")
            else:
                m.forwarded.update((outer, (dep, inner)) for inner, outer in _pairs(m, match.start(), match.group("names")))
    for match in _EXPORT_LIST.finditer(m.text):
        m.local.update((outer, inner) for inner, outer in _pairs(m, match.start(), match.group("names")))
    for match in _EXPORT_DEFAULT.finditer(m.text):
        if match.group("decl") and not match.group("name"):
            raise m.fail(match.start(), "an anonymous default function or class: give it a name")
        m.local["default"] = match.group("name") or DEFAULT_LOCAL
    for match in _EXPORT_DECL.finditer(m.text):
        kind, local = match.group("kind").split()[0], match.group("name")
        if kind in ("let", "var"):
            raise m.fail(match.start(), f"export {kind}: another module would see a copy; export a const, function or class")
        if not local:
            raise m.fail(match.start(), "an exported declaration without one plain name (destructuring)")
        m.local[local] = local
    return m


def _rewrite(m: _Module, late: set[str], *, entry: bool) -> str:
    """``m``'s text with its imports bound from ``__bundle`` and (unless it is the entry) its exports'
    keywords taken out; every ``import``/``export`` left over is an error."""

    def bind(match: re.Match) -> str:
        dep, clause = m.dep(match), match.group("clause").strip()
        source = f"__bundle[{dep!r}]"
        if not clause:
            return ""  # import "./x.js": only run it (it has run: it comes before)
        if clause.endswith("from"):
            clause = clause[:-4]
        parts = _CLAUSE.match(clause)
        if not parts or all(g is None for g in parts.groups()):
            raise m.fail(match.start(), f"cannot bundle the import clause {clause!r}")
        pairs = ([("default", parts.group("default"))] if parts.group("default") else []) + (
            _pairs(m, match.start(), parts.group("names")) if parts.group("names") is not None else [])
        pattern = ", ".join(inner if inner == outer else f"{inner}: {outer}" for inner, outer in pairs)
        locals_ = [outer for _, outer in pairs] + ([parts.group("star")] if parts.group("star") else [])
        if dep in late:
            binds = ([f"({{ {pattern} }} = {source});"] if pairs else []) + (
                [f"{parts.group('star')} = {source};"] if parts.group("star") else [])
            return (f"let {', '.join(locals_)}; (__bundle_late[{dep!r}] ||= []).push(() => {{ {' '.join(binds)} }});")
        return " ".join(([f"const {{ {pattern} }} = {source};"] if pairs else []) + (
            [f"const {parts.group('star')} = {source};"] if parts.group("star") else []))

    text = _IMPORT.sub(bind, m.text)
    if not entry:
        text = _EXPORT_FROM.sub("", text)
        text = _EXPORT_LIST.sub("", text)
        text = _EXPORT_DEFAULT.sub(lambda x: re.sub(r"export\s+default\s+", "", x.group(0), count=1) if x.group("decl")
                                   else f"const {DEFAULT_LOCAL} = ", text)
        text = _EXPORT_DECL.sub(lambda x: x.group(0).replace("export", "", 1).lstrip(), text)
    elif forwards := _EXPORT_FROM.search(text):
        raise m.fail(forwards.start(), "the page's entry script re-exports: not bundled")
    left = _LEFT.search(_EXPORT_DECL.sub("", _EXPORT_LIST.sub("", _EXPORT_DEFAULT.sub("", text))) if entry else text)
    if left:
        raise m.fail(left.start(), "an import/export statement the bundler does not handle")
    return text


def _names(modules: dict[str, _Module], name: str, seen: frozenset[str] = frozenset()) -> dict[str, str]:
    """Every name ``name``'s namespace has → the getter's expression (``export *`` included, not
    its ``default``; a name exported explicitly wins over a star's)."""
    m = modules[name]
    out: dict[str, str] = {}
    for dep in m.star:
        if dep not in seen:
            out.update((k, f"__bundle[{dep!r}][{k!r}]") for k in _names(modules, dep, seen | {name}) if k != "default")
    out.update((k, f"__bundle[{dep!r}]" if inner == "*" else f"__bundle[{dep!r}][{inner!r}]")
               for k, (dep, inner) in m.forwarded.items())
    out.update(m.local)
    return out


def bundle(folder: Path, entry: str) -> str:
    """``entry`` (a module of ``folder``, ``web/js``) with every module it imports as one module."""
    modules: dict[str, _Module] = {}
    order: list[str] = []
    late: dict[str, set[str]] = {}  #: module → the modules it imports through a cycle (bound late)

    def visit(name: str, stack: list[str]) -> None:
        modules[name] = m = _read(folder, name)
        for dep in m.deps:
            if dep in stack or dep == name:
                late.setdefault(name, set()).add(dep)
            elif dep not in modules:
                visit(dep, [*stack, name])
        order.append(name)

    visit(entry, [])
    out = ["const __bundle = {}, __bundle_late = {};"]
    waited = {dep for deps in late.values() for dep in deps}
    for name in order:
        top = name == entry and name not in waited  # (an entry on a cycle is a function like the rest)
        text = _rewrite(modules[name], late.get(name, set()), entry=top)
        if top:
            out += [f"// ---- {name}", text]
            continue
        getters = ", ".join(f"get {k if _NAME.match(k) else repr(k)}() {{ return {v}; }}"
                            for k, v in sorted(_names(modules, name).items()))
        out.append(f"// ---- {name}\n__bundle[{name!r}] = (() => {{\n{text}\n"
                   f"return Object.freeze({{ __proto__: null{', ' if getters else ''}{getters} }});\n}})();")
        if name in waited:
            out.append(f"for (const bind of __bundle_late[{name!r}] || []) bind();")
    return "\n".join(out) + "\n"
