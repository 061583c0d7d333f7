"""Markdown with protected math: ``$…$`` and ``$$…$$`` are kept as TeX in math elements (for
KaTeX in the browser), and a fence that is a live block becomes its placeholder ``<div class="live">``
(or, for a figure, its server-rendered HTML)."""

from __future__ import annotations

import html
import threading
from typing import Any

from markdown_it import MarkdownIt
from markdown_it.rules_block import StateBlock
from markdown_it.rules_inline import StateInline


def _math_inline(state: StateInline, silent: bool) -> bool:
    """``$…$`` (inline) and ``$$…$$`` (display inside a paragraph); ``\\$`` stays a dollar.

    A single ``$`` opens only when followed by a non-space and closes only when preceded by a
    non-space and not followed by a digit, so "costs $5 and $6" stays text; it never runs into
    a code span (a backtick ends the search).
    """
    src, pos = state.src, state.pos
    if src[pos] != "$":
        return False
    if src.startswith("$$", pos):
        end = src.find("$$", pos + 2)
        if end < 0 or end == pos + 2:
            return False
        if not silent:
            tok = state.push("math_inline_display", "span", 0)
            tok.content = src[pos + 2:end]
            tok.markup = "$$"
        state.pos = end + 2
        return True
    if pos + 1 >= state.posMax or src[pos + 1].isspace():
        return False
    end = pos + 1
    tick = src.find("`", pos, state.posMax)  # inline math never runs into a code span
    limit = state.posMax if tick < 0 else tick
    while True:
        end = src.find("$", end)
        if end < 0 or end >= limit:
            return False
        if src[end - 1] == "\\":
            end += 1
            continue
        if src[end - 1].isspace() or (end + 1 < len(src) and src[end + 1].isdigit()):
            end += 1
            continue
        break
    if not silent:
        tok = state.push("math_inline", "span", 0)
        tok.content = src[pos + 1:end]
        tok.markup = "$"
    state.pos = end + 1
    return True


def _math_block(state: StateBlock, start: int, end: int, silent: bool) -> bool:
    """A display block: a line starting with ``$$`` up to the line ending with ``$$``."""
    if state.is_code_block(start):
        return False
    begin = state.bMarks[start] + state.tShift[start]
    line = state.src[begin:state.eMarks[start]]
    if not line.startswith("$$"):
        return False
    rest = line[2:]
    if "$$" in rest:  # one-line block, only when nothing follows the closing $$
        inner, _, tail = rest.partition("$$")
        if tail.strip() or not inner.strip():
            return False
        if silent:
            return True
        content, last = inner, start
    else:
        parts = [rest] if rest.strip() else []
        last = start + 1
        found = False
        while last < end:
            text = state.src[state.bMarks[last] + state.tShift[last]:state.eMarks[last]]
            if text.rstrip().endswith("$$"):
                parts.append(text.rstrip()[:-2])
                found = True
                break
            parts.append(text)
            last += 1
        if not found:
            return False
        if silent:
            return True
        content = "\n".join(p for p in parts)
    tok = state.push("math_block", "div", 0)
    tok.content = content.strip()
    tok.markup = "$$"
    tok.map = [start, last + 1]
    tok.block = True
    state.line = last + 1
    return True


def _render_math(_renderer: Any, tokens: list, idx: int, *_: Any) -> str:
    tok = tokens[idx]
    tex = html.escape(tok.content.strip(), quote=False)
    if tok.type == "math_block":
        return f'<div class="math display">{tex}</div>\n'
    if tok.type == "math_inline_display":
        return f'<span class="math display">{tex}</span>'
    return f'<span class="math inline">{tex}</span>'


def _markdown() -> MarkdownIt:
    md = MarkdownIt("commonmark", {"html": False, "typographer": False})
    md.enable(["table", "strikethrough"])
    md.inline.ruler.before("escape", "math_inline", _math_inline)
    md.block.ruler.before("fence", "math_block", _math_block,
                          {"alt": ["paragraph", "reference", "blockquote", "list"]})
    for name in ("math_inline", "math_inline_display", "math_block"):
        md.add_render_rule(name, _render_math)
    default_fence = md.renderer.rules["fence"]

    def fence(_renderer: Any, tokens: list, idx: int, options: Any, env: Any) -> str:
        tok = tokens[idx]
        live = tok.meta.get("live")
        if live is not None and live.get("figure_html") and "error" not in live:
            return live["figure_html"] + "\n"
        if live is not None:
            kind = html.escape(live["kind"])
            bid = html.escape(live["id"])
            return (f'<div class="live" data-kind="{kind}" data-id="{bid}">'
                    f'<noscript>This interactive block needs JavaScript.</noscript></div>\n')
        return default_fence(tokens, idx, options, env)

    md.add_render_rule("fence", fence)
    return md


MD = _markdown()
MD_LOCK = threading.RLock()


def render_markdown(text: str) -> str:
    """Markdown → HTML with ``$…$``/``$$…$$`` kept as TeX in math elements (for KaTeX)."""
    with MD_LOCK:
        return MD.render(text or "")


def render_inline(text: str) -> str:
    """Markdown of one paragraph without the ``<p>`` wrapper (for prompts and hints)."""
    out = render_markdown(text).strip()
    if out.startswith("<p>") and out.endswith("</p>") and out.count("<p>") == 1:
        out = out[3:-4]
    return out

