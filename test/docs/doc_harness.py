"""Run the examples of README.md and docs/*.md as written: the docs are tests.

The convention (an HTML comment on the line before a fenced block; GitHub does
not render it):

``<!-- doctest: run -->``
    a ```bash / ```python block run as written. Bash: command by command in
    one shell (``set -o pipefail``), each must exit 0, or the code its
    trailing comment gives as ``(exit N)``. Python: the venv's interpreter
    runs the block as a file and must exit 0. Neither may print a traceback.
``<!-- doctest: background -->``
    a bash block of long-running commands (``armdyn_node ... &``): each line is
    started as its own process and kept until the document ends, then stopped
    with SIGINT; it must exit 0 with no traceback, and must not have warned
    that another node has its name. ``armdyn_node`` and
    ``armdyn_sim`` are waited for until they log that their model is loaded
    (or that they wait for one); ``ready="REGEX"`` sets what to wait for.
``<!-- doctest: file=NAME -->``
    the block's text is written to NAME in the working directory.
``<!-- doctest: output -->``
    output shown after a run block: each line (except those containing
    ``...``) must appear, spaces normalised, in what that block printed.
``<!-- doctest: skip reason="..." -->``
    not run here (a ROS workspace, SROS2, the suite itself); the reason is
    required, and a ``test/...py::name`` it names must exist.

Options: ``timeout=S`` (default 120 s per block); on a run block
``expect="TEXT"`` (also ``expect2=`` ...): a value the doc shows, which the
output must contain (spaces normalised). A Python block may carry a
prelude in the same comment, after the first line: code run before the block
that provides what a fragment takes as given (``node``, ``plan``, ...).

Every ```bash/sh/shell/console/python block, and every unlabelled block that
starts with a command, must carry a marker: ``unmarked()`` lists those that do
not, so a new example cannot go untested silently.

Each document runs in order in a fresh temporary directory that mirrors the
repository root through symlinks (``config/``, ``docs/``, ``.venv`` ... are
there; files the text writes land in the temporary directory), with the
venv's ``bin`` first on PATH and a ROS_DOMAIN_ID of its own (215..232, outside
the 1..100 of ``scripts/test.sh``), so names such as ``/armdyn`` stay as
written.

``python test/docs/doc_harness.py --list [--commands]`` prints every example
block (or shell command) and what the harness does with it; ``--run DOC [-v]`` runs one document (``-v``: with the
output of every block). Reading the Markdown: doc_blocks.py.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from doc_blocks import (PYTHON_LANGS, ROOT, Block, Command, DocError, doc_name,  # noqa: E402
                        documents, listing, parse, runs_anything, shell_commands,
                        strip_background, unmarked)

__all__ = ["ROOT", "Block", "DocError", "DocSession", "documents", "listing", "parse",
           "run_document", "runs_anything", "shell_commands", "strip_background", "unmarked"]

DEFAULT_TIMEOUT = 120.0
READY = {"armdyn_node": r"robot model '|waiting for the robot model",
         "armdyn_sim": r"simulating '|waiting for the robot model"}
READY_TIMEOUT = 60.0
STOP_TIMEOUT = 20.0
DOMAIN_IDS = tuple(range(215, 233))
NAME_TAKEN = "other node(s) named"     # ros.graph_checks' warning: two nodes of a doc collide


def first_word(command: str) -> str:
    words = command.split()
    return words[0] if words else ""


@dataclass
class Background:
    command: Command
    proc: subprocess.Popen
    log: Path

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""


class DocSession:
    """One document's run: a working directory, a domain id, its background processes."""

    def __init__(self, doc: str, domain_id: int, keep: bool = False, verbose: bool = False):
        self.doc = doc
        self.verbose = verbose
        self.domain_id = domain_id
        self.keep = keep
        self.scratch = Path(tempfile.mkdtemp(prefix=f"doctest_{Path(doc).stem}_"))
        self.cwd = self.scratch / "work"
        self.meta = self.scratch / "harness"
        self.cwd.mkdir()
        self.meta.mkdir()
        for entry in ROOT.iterdir():
            if entry.name != ".git":
                (self.cwd / entry.name).symlink_to(entry)
        bindir = str(Path(sys.executable).parent)
        self.env = dict(os.environ)
        self.env.pop("ROS_LOCALHOST_ONLY", None)
        self.env.update(PATH=bindir + os.pathsep + self.env.get("PATH", ""),
                        VIRTUAL_ENV=str(Path(bindir).parent),
                        ROS_DOMAIN_ID=str(domain_id),
                        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                        MPLBACKEND="Agg", PYTHONUNBUFFERED="1", PYTHONDONTWRITEBYTECODE="1")
        self.background: list[Background] = []
        self.last_output = ""
        self.ran: list[str] = []
        self.failed = False        # a failed run keeps its directory for a look

    # ---------------------------------------------------------------- blocks
    def run(self, block: Block) -> None:
        if block.kind == "run" and block.lang in PYTHON_LANGS:
            self._python(block)
        elif block.kind == "run":
            self._shell(block)
        elif block.kind == "background":
            self._start(block)
        elif block.kind == "file":
            target = self.cwd / block.options["file"]
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(block.text, encoding="utf-8")
        elif block.kind == "output":
            self._compare(block)
        else:
            return
        if block.kind == "run":
            if "Traceback (most recent call last)" in self.last_output:
                self.fail(block, "it printed a traceback", self.last_output)
            self._expect(block)
        self.ran.append(block.where)
        if self.verbose and block.kind == "run":
            print(f"==== {block.where}\n{self.last_output}", flush=True)

    def _timeout(self, block: Block) -> float:
        return float(block.options.get("timeout", DEFAULT_TIMEOUT))

    def _execute(self, block: Block, argv: list[str]) -> tuple[int, str]:
        proc = subprocess.Popen(argv, cwd=self.cwd, env=self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
                                start_new_session=True)
        try:
            out, _ = proc.communicate(timeout=self._timeout(block))
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
            self.fail(block, f"did not finish within {self._timeout(block):g} s", out)
        return proc.returncode, out

    def _shell(self, block: Block) -> None:
        script = ["set -o pipefail"]
        for c in shell_commands(block):
            first = c.text.splitlines()[0].strip().replace("'", "'\\''")
            script.append(f"printf '%s\\n' '[doctest] {self.doc}:{c.line} $ {first}'")
            script.append(c.text)
            script.append(f"__rc=$?; if [ $__rc -ne {c.expect} ]; then printf '%s\\n' "
                          f"\"[doctest] FAILED {self.doc}:{c.line}: exit $__rc, expected {c.expect}\";"
                          " exit 97; fi")
        path = self.meta / f"block_{block.line}.sh"
        path.write_text("\n".join(script) + "\n", encoding="utf-8")
        rc, out = self._execute(block, ["bash", str(path)])
        self.last_output = out
        if rc != 0:
            failed = re.search(r"\[doctest\] FAILED (\S+): (.*)", out)
            what = f"the command at {failed.group(1)} failed ({failed.group(2)})" if failed \
                else f"the block ended with exit {rc}"
            self.fail(block, what, out)

    def _python(self, block: Block) -> None:
        path = self.meta / f"block_{block.line}.py"
        code = (block.prelude + "\n" if block.prelude else "") + block.text
        path.write_text(code, encoding="utf-8")
        rc, out = self._execute(block, [sys.executable, str(path)])
        self.last_output = out
        if rc != 0:
            self.fail(block, f"the Python block exited {rc}", out)

    def _start(self, block: Block) -> None:
        for c in shell_commands(block):
            command = strip_background(c.text)
            log = self.meta / f"background_{c.line}.log"
            with open(log, "w") as handle:
                proc = subprocess.Popen(["bash", "-c", "exec " + command], cwd=self.cwd, env=self.env,
                                        stdout=handle, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, start_new_session=True)
            started = Background(c, proc, log)
            self.background.append(started)
            ready = block.options.get("ready") or READY.get(first_word(command))
            if ready:
                self._wait_ready(block, started, re.compile(ready))

    def _wait_ready(self, block: Block, started: Background, ready: re.Pattern) -> None:
        deadline = time.monotonic() + float(block.options.get("timeout", READY_TIMEOUT))
        while not ready.search(started.output()):
            if started.proc.poll() is not None:
                self.fail(block, f"`{started.command.text}` (line {started.command.line}) exited "
                          f"{started.proc.returncode} at start", started.output())
            if time.monotonic() > deadline:
                self.fail(block, f"`{started.command.text}` (line {started.command.line}) did not "
                          f"log /{ready.pattern}/ within the timeout", started.output())
            time.sleep(0.1)

    def _expect(self, block: Block) -> None:
        got = " ".join(self.last_output.split())
        for key, want in block.options.items():
            if key.startswith("expect") and " ".join(want.split()) not in got:
                self.fail(block, f"the output lacks the line the doc shows: {want!r}", self.last_output)

    def _compare(self, block: Block) -> None:
        got = {" ".join(line.split()) for line in self.last_output.splitlines()}
        missing = [line for line in block.text.splitlines()
                   if line.strip() and "..." not in line
                   and not any(" ".join(line.split()) in g for g in got)]
        if missing:
            self.fail(block, "the output shown is not what the block before printed; missing lines:\n  "
                      + "\n  ".join(missing), self.last_output)

    # ---------------------------------------------------------------- end
    def fail(self, block: Block, what: str, output: str) -> None:
        self.failed = True
        lines = [f"{block.where} ({block.kind} ```{block.lang}, first line `{block.first_line}`): {what}",
                 f"working directory {self.cwd}, ROS_DOMAIN_ID={self.domain_id}",
                 "---- output ----", output.rstrip()[-6000:]]
        for bg in self.background:
            if bg.proc.poll() is not None:
                lines += [f"---- background `{bg.command.text}` (line {bg.command.line}) exited "
                          f"{bg.proc.returncode} ----", bg.output().rstrip()[-3000:]]
        raise DocError("\n".join(lines))

    def close(self) -> list[str]:
        """Stop the background processes (SIGINT, then wait); the problems found, if any."""
        problems = []
        for bg in reversed(self.background):
            if bg.proc.poll() is not None:
                problems.append(f"{self.doc}:{bg.command.line}: `{bg.command.text}` exited "
                                f"{bg.proc.returncode} before the document ended:\n{bg.output()[-3000:]}")
                continue
            os.killpg(bg.proc.pid, signal.SIGINT)
        for bg in reversed(self.background):
            if bg.proc.returncode is not None:
                continue
            try:
                bg.proc.wait(timeout=STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                os.killpg(bg.proc.pid, signal.SIGKILL)
                bg.proc.wait()
                problems.append(f"{self.doc}:{bg.command.line}: `{bg.command.text}` did not stop "
                                f"within {STOP_TIMEOUT:g} s of SIGINT:\n{bg.output()[-3000:]}")
                continue
            out = bg.output()
            if NAME_TAKEN in out:
                problems.append(f"{self.doc}:{bg.command.line}: `{bg.command.text}` found its name "
                                f"taken by another node of the document:\n{out[-3000:]}")
            if bg.proc.returncode != 0 or "Traceback" in out:
                problems.append(f"{self.doc}:{bg.command.line}: `{bg.command.text}` ended with exit "
                                f"{bg.proc.returncode} after SIGINT:\n{out[-3000:]}")
        if not problems and not self.failed and not self.keep:
            subprocess.run(["rm", "-rf", str(self.scratch)], check=False)
        return problems


def run_document(path: Path, domain_id: int, verbose: bool = False) -> list[str]:
    """Run every marked block of ``path`` in order; the places run. Raises DocError."""
    blocks = parse(path)
    missing = [b for b in blocks if b.kind is None and b.needs_marker()]
    if missing:
        raise DocError("unmarked examples (add <!-- doctest: run|background|file=...|skip reason=... -->):\n"
                       + "\n".join(f"  {b.where}: {b.first_line}" for b in missing))
    session = DocSession(doc_name(path), domain_id, verbose=verbose)
    try:
        for block in blocks:
            session.run(block)
    finally:
        problems = session.close()
    if problems:
        raise DocError("\n\n".join(problems))
    return session.ran


def main(argv: list[str]) -> int:
    if argv[:1] == ["--list"]:
        print("\n".join(listing(commands="--commands" in argv)))
        return 0
    verbose = "-v" in argv
    argv = [a for a in argv if a != "-v"]
    if argv[:1] == ["--run"] and len(argv) == 2:
        domain = int(os.environ.get("ROS_DOMAIN_ID") or DOMAIN_IDS[os.getpid() % len(DOMAIN_IDS)])
        start = time.monotonic()
        try:
            ran = run_document(Path(argv[1]), domain, verbose)
        except DocError as exc:
            print(exc, file=sys.stderr)
            return 1
        print("\n".join(ran))
        print(f"{len(ran)} blocks in {time.monotonic() - start:.1f} s")
        return 0
    print("usage: doc_harness.py --list [--commands] | --run DOC.md [-v]", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
