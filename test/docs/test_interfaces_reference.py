"""docs/interfaces.md carries every armdyn_interfaces definition (msg, srv, action) verbatim.

Each ``armdyn_interfaces/<kind>/<Name>.<ext>`` appears after a marker
``<!-- interface-definition: armdyn_interfaces/<kind>/<Name> -->`` as a ```text
block equal to the file (trailing blank lines aside), and no marker names a file that
does not exist.  ``python3 test/docs/test_interfaces_reference.py`` prints the section
to paste when a definition is added or changed.  (The topics, services, actions and
parameters of the executables are checked against the running code by
test/demo/test_demo_readme.py.)
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "armdyn_interfaces"
INTERFACES = ROOT / "docs" / "interfaces.md"
MARKER = re.compile(r"<!-- interface-definition: (\S+) -->\n```text\n(.*?)```", re.S)
KINDS = (("msg", ".msg"), ("srv", ".srv"), ("action", ".action"))


def definitions() -> dict[str, str]:
    """{armdyn_interfaces/<kind>/<Name>: file text without trailing blank lines}."""
    out = {}
    for kind, ext in KINDS:
        for path in sorted((PACKAGE / kind).glob(f"*{ext}")):
            out[f"armdyn_interfaces/{kind}/{path.stem}"] = path.read_text(encoding="utf-8").rstrip() + "\n"
    return out


def section(defs: dict[str, str]) -> str:
    return "\n".join(f"### `{name}`\n\n<!-- interface-definition: {name} -->\n```text\n{text}```\n"
                     for name, text in defs.items())


def test_every_definition_is_documented_verbatim():
    documented = dict(MARKER.findall(INTERFACES.read_text(encoding="utf-8")))
    defs = definitions()
    missing = sorted(set(defs) - set(documented))
    stale = sorted(set(documented) - set(defs))
    changed = sorted(n for n in set(defs) & set(documented) if documented[n] != defs[n])
    assert not (missing or stale or changed), (
        f"docs/interfaces.md: missing {missing}, naming no file {stale}, differing from the file "
        f"{changed}; `python3 test/docs/test_interfaces_reference.py` prints the section")


if __name__ == "__main__":
    print(section(definitions()))
