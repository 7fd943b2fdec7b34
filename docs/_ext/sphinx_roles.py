"""Griffe extension for the API reference: corrkit's docstrings use a few reStructuredText idioms.

mkdocstrings renders docstrings as Markdown. Double-backtick literals already are Markdown code,
but these are not, so the extension rewrites them (the docstrings stay as they are in ``help()``):

- Sphinx roles (``:func:`~corrkit.x.y```) become code spans (``~`` keeps the last name, as in Sphinx);
- a paragraph ending in the literal-block marker ``::`` ends in a plain colon;
- numpy-style ``Parameters``/``Attributes`` entries written ``name : description`` (corrkit states
  shapes and meaning there, not a type) become ``name`` with an indented description, so the
  description is not mistaken for a type.
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const):`(~?)([^`]+)`")
_LITERAL_MARKER = re.compile(r"(?<=\S)::[ \t]*$", flags=re.M)


def _role(match: re.Match) -> str:
    tilde, target = match.groups()
    target = target.strip()
    if "<" in target and target.endswith(">"):  # :func:`title <target>`
        return f"`{target.split('<', 1)[0].strip()}`"
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


_SECTION = re.compile(r"^(\s*)(Parameters|Attributes|Other Parameters)\n\1-{3,}\n", flags=re.M)
_ENTRY = re.compile(r"^([A-Za-z_][\w, ]*?) : (.+)$")


def _untyped_entries(text: str) -> str:
    """``name : description`` lines of numpy parameter sections as ``name`` + indented description."""
    out: list[str] = []
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        out.append(lines[i])
        head = _SECTION.match("\n".join(lines[i:i + 2]) + "\n")
        if not head:
            i += 1
            continue
        indent = head.group(1)
        out.append(lines[i + 1])
        i += 2
        while i < len(lines) and lines[i].strip() and (lines[i].startswith(indent) or not indent):
            body = lines[i][len(indent):]
            m = _ENTRY.match(body)
            if m and not body.startswith(" "):
                out += [f"{indent}{m.group(1)}", f"{indent}    {m.group(2)}"]
            else:
                out.append(lines[i])
            i += 1
    return "\n".join(out)


def markdown_docstring(text: str) -> str:
    """The docstring with roles as code spans, ``::`` markers as colons and untyped entries fixed."""
    return _untyped_entries(_LITERAL_MARKER.sub(":", _ROLE.sub(_role, text)))


class SphinxRoles(griffe.Extension):
    """Rewrite every loaded object's docstring with :func:`markdown_docstring`."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = markdown_docstring(obj.docstring.value)
