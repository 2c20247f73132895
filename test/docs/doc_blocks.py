"""The Markdown side of the docs harness: fenced blocks, their doctest markers, shell commands.

The convention is described in doc_harness.py, which runs what this module
reads.  ``parse`` checks every marker (kind, options, a skip's reason and the
tests it names); ``unmarked`` lists the example blocks without one.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUNNABLE_LANGS = {"bash", "sh", "shell", "console", "python", "py", "python3"}
PYTHON_LANGS = {"python", "py", "python3"}
COMMAND_WORDS = {"armdyn", "armdyn_node", "armdyn_sim", "armdyn_demo", "python", "python3",
                 "bash", "sh", "source", "cat", "cd", "mkdir", "git", "export", "ros2", "colcon",
                 "rosdep", "pip", "cp", "rm", "ls", "echo", "$"}
KINDS = {"run", "background", "file", "output", "skip"}
FENCE = re.compile(r"^(\s{0,3})(`{3,})\s*([\w+-]*)")
EXIT_NOTE = re.compile(r"#.*\(exit (\d+)\)\s*$")
HEREDOC = re.compile(r"<<-?\s*(['\"]?)(\w+)\1")


class DocError(AssertionError):
    """A documented example failed or is malformed; the message names doc, line and output."""


@dataclass
class Block:
    """One fenced block of a document and its marker."""

    doc: str                 # path relative to the repository root
    line: int                # 1-based line of the opening fence
    lang: str
    text: str
    kind: str | None = None  # None: unmarked
    options: dict = field(default_factory=dict)
    prelude: str = ""

    @property
    def where(self) -> str:
        return f"{self.doc}:{self.line}"

    @property
    def first_line(self) -> str:
        for line in self.text.splitlines():
            if line.strip():
                return line.strip()
        return ""

    def needs_marker(self) -> bool:
        if self.lang in RUNNABLE_LANGS:
            return True
        if self.lang:
            return False
        code = [line.split() for line in self.text.splitlines()
                if line.strip() and not line.lstrip().startswith("#")]
        words = code[0] if code else []
        return bool(words) and (words[0] in COMMAND_WORDS or words[0].startswith((".venv/", "./")))


def parse_marker(comment: str, where: str) -> tuple[str, dict, str]:
    """(kind, options, prelude) of the text of a ``<!-- doctest: ... -->`` comment."""
    body = comment.strip()[len("<!--"):].rstrip()
    body = body[:-len("-->")] if body.endswith("-->") else body
    head, _, prelude = body.strip()[len("doctest:"):].partition("\n")
    try:
        tokens = shlex.split(head)
    except ValueError as exc:
        raise DocError(f"{where}: cannot read the doctest marker {head!r}: {exc}") from None
    kind, options = None, {}
    for token in tokens:
        key, eq, value = token.partition("=")
        if key == "file" and eq:
            kind = "file"
            options["file"] = value
        elif eq:
            options[key] = value
        elif key in KINDS and kind is None:
            kind = key
        else:
            raise DocError(f"{where}: unknown doctest marker word {token!r} (kinds: {sorted(KINDS)})")
    if kind is None:
        raise DocError(f"{where}: doctest marker without a kind: {head!r}")
    if kind == "skip" and not options.get("reason", "").strip():
        raise DocError(f"{where}: doctest: skip needs reason=\"...\"")
    return kind, options, prelude.strip("\n")


def doc_name(path: Path) -> str:
    """``path`` relative to the repository root when it is inside it."""
    path = path.resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


def parse(path: Path) -> list[Block]:
    """Every fenced block of the Markdown file ``path``, with its marker if it has one."""
    doc = doc_name(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, i = [], 0
    while i < len(lines):
        match = FENCE.match(lines[i])
        if not match:
            i += 1
            continue
        indent, fence, lang = match.groups()
        start, body = i, []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i])
            i += 1
        if i < len(lines) and lines[i].strip().strip("`"):
            raise DocError(f"{doc}:{i + 1}: text after a closing fence ({lines[i].strip()!r}): "
                           "Markdown does not close the block there, the rest renders as code")
        if i == len(lines):
            raise DocError(f"{doc}:{start + 1}: a code block that is never closed")
        block = Block(doc, start + 1, lang.lower(), "\n".join(body) + "\n")
        j = start - 1
        while j >= 0 and not lines[j].strip():
            j -= 1
        if j >= 0 and lines[j].rstrip().endswith("-->"):
            k = j
            while k >= 0 and "<!--" not in lines[k]:
                k -= 1
            comment = "\n".join(lines[k:j + 1])
            if comment.lstrip().startswith("<!-- doctest:"):
                block.kind, block.options, block.prelude = parse_marker(comment, block.where)
        blocks.append(block)
        i += 1
    for block in blocks:
        check_block(block)
    return blocks


def check_block(block: Block) -> None:
    if block.kind in ("run", "background") and block.lang not in RUNNABLE_LANGS:
        raise DocError(f"{block.where}: doctest: {block.kind} on a ```{block.lang or '(no language)'}"
                       " block: label it ```bash or ```python")
    if block.kind == "background" and block.lang in PYTHON_LANGS:
        raise DocError(f"{block.where}: doctest: background is for shell commands")
    if block.prelude and block.lang not in PYTHON_LANGS:
        raise DocError(f"{block.where}: a prelude is only for Python blocks")
    if block.kind == "skip":
        for ref in re.findall(r"(test/[\w/.-]+\.py)(?:::(\w+))?", block.options["reason"]):
            file, name = ROOT / ref[0], ref[1]
            if not file.is_file() or (name and f"def {name}(" not in file.read_text()):
                raise DocError(f"{block.where}: the skip reason names {'::'.join(filter(None, ref))},"
                               " which does not exist")


def documents(root: Path = ROOT) -> list[Path]:
    """The documents under test: *.md at the repository root and docs/*.md."""
    return sorted(root.glob("*.md")) + sorted((root / "docs").glob("*.md"))


def unmarked(paths=None) -> list[Block]:
    return [b for p in (paths or documents()) for b in parse(p) if b.kind is None and b.needs_marker()]


# ------------------------------------------------------------------ shell commands
@dataclass
class Command:
    line: int      # 1-based line in the document
    text: str
    expect: int = 0


def shell_commands(block: Block) -> list[Command]:
    """The block's logical commands: continuation lines joined, here-documents kept whole."""
    lines = block.text.splitlines()
    commands, i = [], 0
    while i < len(lines):
        raw = lines[i]
        stripped = raw.strip()
        if block.lang == "console":
            if not stripped.startswith("$ "):
                i += 1
                continue
            raw = stripped[2:]
            stripped = raw
        if not stripped or stripped.startswith("#"):
            i += 1
            continue
        start, text = i, [raw]
        while text[-1].rstrip().endswith("\\") and i + 1 < len(lines):
            i += 1
            text.append(lines[i])
        heredoc = HEREDOC.search("\n".join(text))
        if heredoc:
            end = heredoc.group(2)
            while i + 1 < len(lines):
                i += 1
                text.append(lines[i])
                if lines[i].strip() == end:
                    break
        note = EXIT_NOTE.search(text[0] if heredoc else text[-1])
        commands.append(Command(block.line + 1 + start, "\n".join(text),
                                int(note.group(1)) if note else 0))
        i += 1
    return commands


def strip_background(text: str) -> str:
    """A background command without its trailing comment and ``&``."""
    out = text
    quoted = re.sub(r"'[^']*'|\"[^\"]*\"", lambda m: "_" * len(m.group(0)), out)
    hash_at = quoted.find(" #")
    if hash_at >= 0:
        out = out[:hash_at]
    out = out.rstrip()
    return out[:-1].rstrip() if out.endswith("&") else out


def runs_anything(path: Path) -> bool:
    return any(b.kind in ("run", "background", "file") for b in parse(path))


def listing(paths=None, commands: bool = False) -> list[str]:
    """``doc:line<TAB>kind<TAB>first line`` of every example block (with ``commands``: of every
    shell command of the run and background blocks, by its own line)."""
    rows = []
    for path in paths or documents():
        for b in parse(path):
            if b.kind is None and not b.needs_marker():
                continue
            kind = b.kind or "UNMARKED"
            if b.kind == "skip":
                kind += f" ({b.options['reason']})"
            if commands and b.kind in ("run", "background") and b.lang not in PYTHON_LANGS:
                rows += [f"{b.doc}:{c.line}\t{b.kind}\t{c.text.splitlines()[0].strip()}"
                         for c in shell_commands(b)]
            else:
                rows.append(f"{b.where}\t{kind}\t{b.first_line}")
    return rows
