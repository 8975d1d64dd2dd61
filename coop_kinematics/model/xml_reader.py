"""XML read the way ROS reads a URDF: tinyxml2's rules, not a conforming XML parser's.

urdfdom (``urdf::parseURDF`` in urdf_parser/src/model.cpp, used by robot_state_publisher,
the ``urdf`` C++ package and Pinocchio) hands the text to tinyxml2 (``XMLDocument::Parse``).
tinyxml2 has no namespaces, no DTD and no encodings, and it accepts much that XML 1.0 refuses
(``--`` in comments, a bare ``&`` or ``<`` in attribute values, undeclared prefixes, bytes that
are not UTF-8, whitespace before the XML declaration, text between elements at the top level).
A conforming parser (expat, libxml2) therefore refuses descriptions that ROS loads; this module
implements tinyxml2's own grammar instead (tinyxml2 10/11, tinyxml2.cpp):

- ``XMLDocument::Parse``: leading whitespace, then a UTF-8 byte-order mark, are skipped; the
  text ends at the first NUL character (urdfdom passes ``std::string::c_str()``).
- ``XMLDocument::Identify`` / ``XMLNode::ParseDeep``: after whitespace, ``<?`` starts a
  declaration or processing instruction (to ``?>``), ``<!--`` a comment (to ``-->``),
  ``<![CDATA[`` character data (to ``]]>``), ``<!`` anything else such as a DOCTYPE (to the first
  ``>``, never interpreted), ``<`` an element, anything else text (to the next ``<``; text that
  reaches the end of the document is an error). Several top-level elements may follow each
  other; a closing tag at the top level ends the document.
- ``XMLElement::ParseDeep`` / ``ParseAttributes`` / ``XMLAttribute::ParseDeep``: ``<``, optional
  whitespace, an optional ``/`` (closing tag), a name; then attributes ``name = "value"`` or
  ``'value'`` separated by optional whitespace; ``>`` or ``/>``. Names start with an ASCII
  letter, ``_``, ``:`` or any non-ASCII character and go on with those, digits, ``.`` and ``-``
  (``XMLUtil::IsNameStartChar`` / ``IsNameChar``), so ``drake:acceleration`` is one plain name.
  A repeated attribute is an error; an end tag must name the open element.
- ``StrPair::GetStr`` on attribute values: CR LF, LF CR and lone CR become LF; ``&quot;``,
  ``&amp;``, ``&apos;``, ``&lt;``, ``&gt;`` and ``&#N;`` / ``&#xH;`` are replaced (a single pass);
  any other ``&`` stays as it is. Whitespace inside a value is kept (no XML normalisation).
- ``TINYXML2_MAX_ELEMENT_DEPTH`` (500, counting the document): at most 498 nested elements.

One deliberate difference: tinyxml2 refuses a ``<?...?>`` anywhere but before every other node
(``XML_ERROR_PARSING_DECLARATION``); here processing instructions are skipped wherever they are,
as XML allows. Entities are never expanded beyond the five above, so no DTD, external entity
or entity expansion can do anything.

Only elements and their attributes are kept (comments, text, declarations are skipped).
"""

from __future__ import annotations

import codecs
import re
from collections.abc import Iterator
from typing import NamedTuple

# XMLUtil::IsWhiteSpace: ASCII isspace() in the C locale
_WHITESPACE = " \t\n\v\f\r"
_SKIP_WHITESPACE = re.compile(r"[ \t\n\v\f\r]*")
_NAME_START = r"A-Za-z_:\u0080-\U0010ffff"
# StrPair::ParseName: possessive, as tinyxml2 never gives back a name character
_NAME_PATTERN = rf"[{_NAME_START}][{_NAME_START}0-9.\-]*+"
_NAME = re.compile(_NAME_PATTERN)
_ATTRIBUTE = re.compile(rf"({_NAME_PATTERN})[ \t\n\v\f\r]*=[ \t\n\v\f\r]*"
                        r"(?:\"([^\"]*)\"|'([^']*)')")
_NEWLINES = re.compile(r"\r\n|\n\r|\r")
_ENTITY = re.compile(r"&(?:(quot|amp|apos|lt|gt)|#x([0-9a-fA-F]+)|#([0-9]+));")
_NAMED_ENTITIES = {"quot": '"', "amp": "&", "apos": "'", "lt": "<", "gt": ">"}
MAX_NESTED_ELEMENTS = 498  # TINYXML2_MAX_ELEMENT_DEPTH = 500 includes the document level
_DECLARED_ENCODING = re.compile(
    rb"[ \t\n\v\f\r]*<\?xml[^>]*?encoding[ \t\n\v\f\r]*=[ \t\n\v\f\r]*[\"']([A-Za-z0-9._\-]+)[\"']"
)
_ASCII_PROBE = "<?xml version=\"1.0\" encoding='x'?><robot name=\"a-b_c.d:e\"/> &#;\t\n"


# XMLDocument::Identify, in its order: what starts a node that is skipped, what ends it
_SKIPPED = (("<?", "?>", "processing instruction"), ("<!--", "-->", "comment"),
            ("<![CDATA[", "]]>", "CDATA section"), ("<!", ">", "<! declaration"))


class XmlSyntaxError(ValueError):
    """Text that tinyxml2 would not parse: ``line`` (1-based) and a one-line ``problem``."""

    def __init__(self, line: int, problem: str) -> None:
        self.line = line
        self.problem = problem
        super().__init__(f"line {line}: {problem}")


class XmlElement(NamedTuple):
    """One element: its name as written (``drake:joint``), its attributes (values with
    tinyxml2's entity and newline processing), its child elements in order, its line."""

    name: str
    attributes: dict[str, str]
    children: tuple[XmlElement, ...]
    line: int

    def first(self, name: str) -> XmlElement | None:
        """The first child element called ``name`` (tinyxml2 ``FirstChildElement(name)``)."""
        for child in self.children:
            if child.name == name:
                return child
        return None

    def each(self, name: str) -> Iterator[XmlElement]:
        """Every child element called ``name``, in document order."""
        return (child for child in self.children if child.name == name)


def decode_xml_bytes(data: bytes) -> str:
    """Text of a URDF file's bytes, for ``read_xml``.

    tinyxml2 reads bytes as UTF-8 whatever the declaration says. Here the encoding named in the
    XML declaration is honoured when Python knows it and it writes ASCII as ASCII (ISO-8859-1,
    windows-1252, ...), so names keep the characters their author meant; otherwise UTF-8.
    Bytes that do not decode are kept as surrogate escapes: harmless in comments and in
    everything that is never read, and refused by the URDF reader where a name or number is
    read (``has_undecodable``). UTF-16 and UTF-32 texts are refused: tinyxml2 reads none.
    """
    for bom, name in ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
                      (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16")):
        if data.startswith(bom):
            raise XmlSyntaxError(1, f"the text is {name}; urdfdom (tinyxml2) reads only UTF-8")
    data = data.split(b"\0", 1)[0]
    encoding = "utf-8"
    start = data.lstrip(_WHITESPACE.encode("ascii"))
    declared = None if start.startswith(codecs.BOM_UTF8) else _DECLARED_ENCODING.match(start)
    if declared and _writes_ascii_as_ascii(declared.group(1).decode("ascii")):
        encoding = declared.group(1).decode("ascii")
    return data.decode(encoding, errors="surrogateescape")


def _writes_ascii_as_ascii(encoding: str) -> bool:
    try:
        return _ASCII_PROBE.encode(encoding) == _ASCII_PROBE.encode("ascii")
    except (LookupError, UnicodeError):
        return False


_UNDECODABLE = re.compile("[\udc80-\udcff]")


def has_undecodable(text: str) -> bool:
    """Whether ``text`` holds bytes that did not decode (surrogate escapes)."""
    return _UNDECODABLE.search(text) is not None


_UNPRINTABLE = re.compile(r"[\x00-\x1f\x7f\udc80-\udcff]")
# repr's \udcNN of an undecodable byte (after an even run of backslashes: not a literal one)
_SURROGATE_ESCAPE = re.compile(r"(?<!\\)((?:\\\\)*)\\udc([89a-f][0-9a-f])")


def shown(text: str) -> str:
    """``text`` for a one-line message: control characters and undecodable bytes written as
    ``\\n``, ``\\t``, ``\\xNN``."""
    return _UNPRINTABLE.sub(_escape, text)


def quoted(text: str) -> str:
    """``text`` in quotes for a message, unambiguously: ``repr`` (a name holding a quote is
    written ``"'j1"``, a backslash ``\\\\``), with undecodable bytes as ``\\xNN``.

    Example:
        >>> print(quoted("j1"), quoted("'j1"), quoted("caf\\udce9"))
        'j1' "'j1" 'caf\\xe9'
    """
    return _SURROGATE_ESCAPE.sub(r"\1\\x\2", repr(text))


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group(0))
    code = code - 0xDC00 if code >= 0xDC80 else code
    return {0x0A: "\\n", 0x0D: "\\r", 0x09: "\\t"}.get(code, f"\\x{code:02x}")


def _attribute_value(raw: str) -> str:
    """StrPair::GetStr with NEEDS_NEWLINE_NORMALIZATION | NEEDS_ENTITY_PROCESSING."""
    if "\r" in raw:
        raw = _NEWLINES.sub("\n", raw)
    if "&" not in raw:
        return raw
    return _ENTITY.sub(_entity_text, raw)


def _entity_text(match: re.Match[str]) -> str:
    named, hexadecimal, decimal = match.groups()
    if named:
        return _NAMED_ENTITIES[named]
    code = int(hexadecimal, 16) if hexadecimal else int(decimal)
    if code == 0 or code > 0x10FFFF or 0xD800 <= code <= 0xDFFF:
        return match.group(0)  # XMLUtil::GetCharacterRef refuses it: the text stays
    return chr(code)


class _Open:
    __slots__ = ("attributes", "children", "line", "name")

    def __init__(self, name: str, attributes: dict[str, str], line: int) -> None:
        self.name = name
        self.attributes = attributes
        self.children: list[XmlElement] = []
        self.line = line


class _Lines:
    """Line numbers of positions read in increasing order (one pass over the text)."""

    def __init__(self, text: str) -> None:
        self._text = text
        self._pos = 0
        self._line = 1

    def at(self, pos: int) -> int:
        if pos < self._pos:
            return self._text.count("\n", 0, pos) + 1
        self._line += self._text.count("\n", self._pos, pos)
        self._pos = pos
        return self._line


def read_xml(text: str) -> tuple[XmlElement, ...]:
    """The top-level elements of ``text``, read with tinyxml2's rules (module docstring).

    Raises XmlSyntaxError (line and one-line problem) where tinyxml2 reports an error.
    """
    text = text.split("\0", 1)[0]
    pos = _SKIP_WHITESPACE.match(text).end()
    if text.startswith("\ufeff", pos):
        pos += 1
    lines = _Lines(text)
    if _SKIP_WHITESPACE.match(text, pos).end() >= len(text):
        raise XmlSyntaxError(lines.at(len(text)), "the document is empty")
    top: list[XmlElement] = []
    stack: list[_Open] = []
    end = len(text)
    while True:
        pos = _SKIP_WHITESPACE.match(text, pos).end()
        if pos >= end:
            break
        if text[pos] != "<":
            close = text.find("<", pos)
            if close < 0:
                if stack:
                    break  # reported below as the open element that is never closed
                raise XmlSyntaxError(lines.at(pos), "text after the last element")
            pos = close
            continue
        if text[pos + 1:pos + 2] not in ("?", "!"):
            pos = _read_tag(text, pos, lines, top, stack)
            if pos < 0:
                return tuple(top)  # a closing tag at the top level ends the document
            continue
        for opening, closing, what in _SKIPPED:
            if text.startswith(opening, pos):
                close = text.find(closing, pos + len(opening))
                if close < 0:
                    raise XmlSyntaxError(lines.at(pos), f"{what} never closed ('{closing}')")
                pos = close + len(closing)
                break
    if stack:
        raise XmlSyntaxError(stack[-1].line, f"<{shown(stack[-1].name)}> is never closed")
    return tuple(top)


def _read_tag(text: str, start: int, lines: _Lines, top: list[XmlElement],
              stack: list[_Open]) -> int:
    """One tag from ``start`` ('<'): the position after it, or -1 for a top-level end tag."""
    line = lines.at(start)
    name, attributes, is_end_tag, self_closed, pos = _tag(text, start, line, lines)
    if is_end_tag and not self_closed:
        if not stack:
            return -1
        element = stack.pop()
        if element.name != name:
            raise XmlSyntaxError(line, f"<{shown(element.name)}> (line {element.line}) is "
                                 f"closed by </{shown(name)}>")
        _append(XmlElement(element.name, element.attributes, tuple(element.children),
                           element.line), top, stack)
        return pos
    if self_closed:  # even an end tag written </x/>: tinyxml2 makes it an empty element
        _append(XmlElement(name, attributes, (), line), top, stack)
        return pos
    if len(stack) >= MAX_NESTED_ELEMENTS:
        raise XmlSyntaxError(line, f"elements nested deeper than {MAX_NESTED_ELEMENTS} levels "
                             "(tinyxml2's limit)")
    stack.append(_Open(name, attributes, line))
    return pos


def _tag(text: str, start: int, line: int, lines: _Lines
         ) -> tuple[str, dict[str, str], bool, bool, int]:
    """(name, attributes, is an end tag, ends with '/>', position after it) of the tag at
    ``start``: XMLElement::ParseDeep / ParseAttributes step by step (naming any error)."""
    pos = _SKIP_WHITESPACE.match(text, start + 1).end()
    is_end_tag = text.startswith("/", pos)
    if is_end_tag:
        pos += 1
    name_match = _NAME.match(text, pos)
    if name_match is None:
        raise XmlSyntaxError(line, "'<' is not followed by an element name")
    name = name_match.group(0)
    pos = name_match.end()
    attributes: dict[str, str] = {}
    while True:
        pos = _SKIP_WHITESPACE.match(text, pos).end()
        if pos >= len(text):
            raise XmlSyntaxError(line, f"the tag <{shown(name)}> never ends")
        char = text[pos]
        if char == ">":
            return name, attributes, is_end_tag, False, pos + 1
        if text.startswith("/>", pos):
            return name, attributes, is_end_tag, True, pos + 2
        attribute = _ATTRIBUTE.match(text, pos)
        if attribute is None:
            if _NAME.match(text, pos):
                raise XmlSyntaxError(lines.at(pos),
                                     f"malformed attribute in <{shown(name)}> (name=\"value\")")
            raise XmlSyntaxError(lines.at(pos),
                                 f"unexpected {shown(repr(char))} in the tag <{shown(name)}>")
        key, double_quoted, single_quoted = attribute.groups()
        if key in attributes:
            raise XmlSyntaxError(lines.at(pos),
                                 f"attribute {quoted(key)} repeated in <{shown(name)}>")
        attributes[key] = _attribute_value(
            double_quoted if double_quoted is not None else single_quoted)
        pos = attribute.end()


def _append(element: XmlElement, top: list[XmlElement], stack: list[_Open]) -> None:
    (stack[-1].children if stack else top).append(element)
