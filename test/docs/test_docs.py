"""The examples of README.md and docs/*.md, run as written (convention: doc_harness.py).

* every example block carries a doctest marker (run, background, file,
  output, or skip with a reason), so a new one cannot go untested silently;
* each document's examples run in the order of the text, in a fresh
  directory, against real armdyn_node / armdyn_sim processes on a
  ROS_DOMAIN_ID that no other node uses;
* the parser itself on a small document: here-documents, continuation
  lines, ``(exit N)`` notes, unmarked and malformed blocks.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import doc_harness  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import free_domain  # noqa: E402

DOCS = doc_harness.documents()


def free_domain_id(index: int) -> int:
    """A domain id of 215..232 on which no node is seen (start derived from the pid)."""
    try:
        return free_domain.free_domain_id(doc_harness.DOMAIN_IDS, index)
    except RuntimeError as exc:
        pytest.fail(str(exc))


def test_every_example_is_marked():
    missing = doc_harness.unmarked(DOCS)
    assert not missing, "examples with no doctest marker (see test/docs/doc_harness.py):\n" + "\n".join(
        f"  {b.where}: {b.first_line}" for b in missing)


@pytest.mark.parametrize("path", DOCS, ids=[str(p.relative_to(doc_harness.ROOT)) for p in DOCS])
def test_document_examples_run_as_written(path):
    if not doc_harness.runs_anything(path):
        assert all(b.kind != "run" for b in doc_harness.parse(path))
        return
    ran = doc_harness.run_document(path, free_domain_id(DOCS.index(path)))
    assert ran


SAMPLE = """\
Text.

<!-- doctest: run -->
```bash
cat > a.csv <<'EOF'
x,y
EOF
armdyn param set /armdyn gravity "[0, 0]"   # refused (exit 1)
armdyn call simulate --a 1 \\
    --b 2
```

```text
output, not a command
```

```
# a comment first
armdyn echo /x
```

<!-- doctest: prelude-less
-->
```python
print(1)
```
"""


def test_parser_on_a_sample(tmp_path):
    doc = tmp_path / "sample.md"
    doc.write_text(SAMPLE.replace("<!-- doctest: prelude-less\n-->\n", ""))
    blocks = doc_harness.parse(doc)
    assert [b.kind for b in blocks] == ["run", None, None, None]
    commands = doc_harness.shell_commands(blocks[0])
    assert [(c.line, c.expect) for c in commands] == [(5, 0), (8, 1), (9, 0)]
    assert commands[0].text.endswith("EOF") and commands[2].text.endswith("--b 2")
    assert [b.line for b in doc_harness.unmarked([doc])] == [17, 22]
    assert doc_harness.strip_background('armdyn_node -p a:="x # y" &   # note') == 'armdyn_node -p a:="x # y"'


def test_parser_refuses_bad_markers(tmp_path):
    doc = tmp_path / "bad.md"
    doc.write_text(SAMPLE)
    with pytest.raises(doc_harness.DocError, match="unknown doctest marker word 'prelude-less'"):
        doc_harness.parse(doc)
    doc.write_text('<!-- doctest: skip -->\n```bash\nls\n```\n')
    with pytest.raises(doc_harness.DocError, match="skip needs reason"):
        doc_harness.parse(doc)
    doc.write_text('<!-- doctest: skip reason="see test/docs/no_such.py" -->\n```bash\nls\n```\n')
    with pytest.raises(doc_harness.DocError, match="does not exist"):
        doc_harness.parse(doc)
    doc.write_text('<!-- doctest: run -->\n```text\nls\n```\n')
    with pytest.raises(doc_harness.DocError, match="label it"):
        doc_harness.parse(doc)
    doc.write_text('```bash\nls\n``` and more text\n')
    with pytest.raises(doc_harness.DocError, match="bad.md:3: text after a closing fence"):
        doc_harness.parse(doc)
    doc.write_text('text\n```bash\nls\n')
    with pytest.raises(doc_harness.DocError, match="bad.md:2: a code block that is never closed"):
        doc_harness.parse(doc)


def test_output_and_expect_checks_compare_with_what_ran():
    session = doc_harness.DocSession("sample.md", doc_harness.DOMAIN_IDS[0])
    try:
        session.last_output = "Result:  0 error(s)\n  1.0000   2.0000\n"
        shown = doc_harness.Block("sample.md", 1, "", "Result: 0 error(s)\n1.0000 2.0000\n... anything\n",
                                  kind="output")
        session.run(shown)
        wrong = doc_harness.Block("sample.md", 9, "", "1.0000 2.0001\n", kind="output")
        with pytest.raises(doc_harness.DocError, match=r"sample.md:9 .*missing lines:\n  1.0000 2.0001"):
            session.run(wrong)
        ran = doc_harness.Block("sample.md", 20, "bash", "echo 'a  b'\n", kind="run",
                                options={"expect": "a b"})
        session.run(ran)
        ran.options["expect"] = "a c"
        with pytest.raises(doc_harness.DocError, match="lacks the line the doc shows: 'a c'"):
            session.run(ran)
        session.run(doc_harness.Block("sample.md", 25, "yaml", "a: 1\n", kind="file",
                                      options={"file": "d/x.yaml"}))
        assert (session.cwd / "d" / "x.yaml").read_text() == "a: 1\n"
        assert (session.cwd / "config" / "ur5e.yaml").is_file()        # the repository, through symlinks
        python = doc_harness.Block("sample.md", 27, "python", "raise SystemExit(0)\n", kind="run",
                                   prelude="import sys\nsys.stderr.write('Traceback (most recent call last)\\n')")
        with pytest.raises(doc_harness.DocError, match="sample.md:27 .*printed a traceback"):
            session.run(python)
        failing = doc_harness.Block("sample.md", 30, "bash", "true\nfalse   # (exit 1)\nfalse\n", kind="run")
        with pytest.raises(doc_harness.DocError, match=r"command at sample.md:33 failed \(exit 1, expected 0\)"):
            session.run(failing)
    finally:
        problems = session.close()
        shutil.rmtree(session.scratch, ignore_errors=True)     # kept after a failure, for a look
        assert problems == []
