"""The command blocks of README.md and docs/*.md, and how their shown output is compared.

Conventions of the markdown (CONTRIBUTING.md, "Documentation"):

* a ```` ```console ```` block is a terminal session: each line ``$ CMD`` is a command (a trailing
  ``\\`` continues it), the lines after it up to the next ``$`` its output as shown: what it prints
  on stdout (progress and status lines on stderr are not shown), or for a command that fails
  (``error:`` shown) its stderr and stdout;
* a ```` ```sh ```` block holds commands only (``# ...`` comments), whose output is not shown;
* any other fenced block is not run, and may hold no ``$ `` line (so that no command hides);
* HTML comments right above a block's fence tell the test how to run it, one each::

      <!-- doc-test skip: why it is not run (long, needs a network, ...) -->
      <!-- doc-test slow: why it takes more than a few seconds (pytest -m slow) -->
      <!-- doc-test realtime: why it runs on the real clock (pytest -m realtime) -->
      <!-- doc-test setup: a shell command run first, unseen (the block says how it is made) -->
      <!-- doc-test excerpt: why the shown output is a part (its lines in order, gaps allowed) -->
      <!-- doc-test background-output: this block is the output of the last ``$ CMD &`` above -->
      <!-- doc-test file: NAME -->  (above a block that is not run: its text is the file NAME in
                                     the folder of every later block of the same document)

Shape of an output: every number becomes ``#``, runs of blanks one blank and the folders of an
absolute path ``.../``, so that the figures and the machine's paths may vary and the lines, words,
units and keys may not; a JSON object line compares its keys
(recursively) instead; a line ``...`` in the shown output stands for any number of lines.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN_LANGS = ("console", "sh")
DIRECTIVES = ("skip", "slow", "realtime", "setup", "excerpt", "background-output", "file")

_FENCE = re.compile(r"^(```+)\s*([\w-]*)")
_MARK = re.compile(r"^<!--\s*doc-test\s+([\w-]+)\s*:\s*(.*?)\s*-->\s*$")


@dataclass
class Command:
    """One ``$ CMD`` of a console block (or one line of a sh block) and its shown output."""

    cmd: str
    shown: list[str] = field(default_factory=list)
    background: bool = False


@dataclass
class Block:
    """One fenced block of a document, with the doc-test directives above it."""

    path: Path
    line: int  # 1-based line of the opening fence
    lang: str
    body: list[str]
    marks: dict[str, list[str]]

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"

    def commands(self) -> list[Command]:
        """The commands of a console or sh block, with the output each shows."""
        out: list[Command] = []
        if self.lang == "sh":
            for raw in _joined(self.body):
                cmd = _strip_comment(raw).strip()
                if cmd:
                    out.append(Command(cmd.removesuffix("&").strip(), [], cmd.endswith("&")))
            return out
        lines = iter(_joined(self.body))
        for line in lines:
            if line.startswith("$ "):
                cmd = _strip_comment(line[2:]).strip()
                out.append(Command(cmd.removesuffix("&").strip(), [], cmd.endswith("&")))
            elif out:
                out[-1].shown.append(line)
            elif line.strip():
                raise ValueError(f"{self.id}: output before the first '$ ' command: {line!r}")
        return out


def _joined(lines: list[str]) -> list[str]:
    out: list[str] = []
    for line in lines:
        if out and out[-1].endswith("\\"):
            out[-1] = out[-1][:-1].rstrip() + " " + line.strip()
        else:
            out.append(line)
    return out


def _strip_comment(cmd: str) -> str:
    """A shell line without its trailing ``# comment`` (a ``#`` after a blank, outside quotes)."""
    quote = None
    for i, ch in enumerate(cmd):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or cmd[i - 1] in " \t"):
            return cmd[:i]
    return cmd


def parse_blocks(path: Path) -> list[Block]:
    """Every fenced block of a markdown file, with the doc-test directives right above it."""
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks, i = [], 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, lang = m.group(1), m.group(2)
        j = i + 1
        while j < len(lines) and not lines[j].startswith(fence):
            j += 1
        marks: dict[str, list[str]] = {}
        k = i - 1
        while k >= 0 and (_MARK.match(lines[k]) or (not lines[k].strip() and k == i - 1)):
            mm = _MARK.match(lines[k])
            if mm:
                name, text = mm.group(1), mm.group(2)
                if name not in DIRECTIVES:
                    raise ValueError(f"{path}:{k + 1}: unknown doc-test directive {name!r} ({DIRECTIVES})")
                if not text:
                    raise ValueError(f"{path}:{k + 1}: doc-test {name}: give the reason or the command")
                marks.setdefault(name, []).insert(0, text)
            k -= 1
        blocks.append(Block(path, i + 1, lang, lines[i + 1 : j], marks))
        i = j + 1
    return blocks


# ---- shapes ------------------------------------------------------------------------------------------
_UUID = re.compile(r"\{?[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}\}?")
_ABS_DIR = re.compile(r"(?<![\w.~])/(?:[\w.+-]+/)+")
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?")


def line_shape(line: str):
    """A line with its figures blanked: numbers -> '#', blank runs -> ' '; a JSON object -> its keys."""
    s = line.strip()
    if s.startswith("{") and s.endswith("}"):
        try:
            return ("json", _keys(json.loads(s)))
        except ValueError:
            pass
    s = _UUID.sub("{uuid}", s)
    s = _ABS_DIR.sub(".../", s)
    s = _NUMBER.sub("#", s)
    return re.sub(r"\s+", " ", s)


def _keys(obj):
    if isinstance(obj, dict):
        return tuple(sorted((k, _keys(v)) for k, v in obj.items()))
    return None


def terminal_lines(text: str) -> list[str]:
    """What a terminal leaves on screen: a carriage return overwrites its line; trailing blanks go."""
    out = []
    for line in text.split("\n"):
        parts = [p for p in line.split("\r") if p.strip()]
        out.append(parts[-1].rstrip() if parts else "")
    while out and not out[-1]:
        out.pop()
    return out


def shape_mismatch(shown: list[str], actual: list[str], excerpt: bool = False) -> str | None:
    """None when ``actual`` has the shape of ``shown``, else what differs.

    ``...`` lines of ``shown`` match any run of lines; with ``excerpt`` the shown lines need only
    appear in order (any lines between).
    """
    while shown and not shown[-1].strip():
        shown = shown[:-1]
    act = [line_shape(a) for a in actual]
    segments: list[list[str]] = [[]]
    for s in shown:
        if s.strip() == "...":
            segments.append([])
        else:
            segments[-1].append(s)
    pos = 0
    for n, seg in enumerate(segments):
        want = [line_shape(s) for s in seg]
        if excerpt:
            for w, s in zip(want, seg):
                try:
                    pos = act.index(w, pos) + 1
                except ValueError:
                    return f"shown line not in the output (in order): {s!r}"
            continue
        anchored = n == 0
        if anchored:
            if act[pos : pos + len(want)] != want:
                return _first_difference(seg, actual[pos : pos + len(want)], want, act[pos : pos + len(want)])
            pos += len(want)
        else:
            for start in range(pos, len(act) - len(want) + 1):
                if act[start : start + len(want)] == want:
                    pos = start + len(want)
                    break
            else:
                return f"shown lines after '...' not found in the output in order: {seg[:2]!r}"
    if not excerpt and segments[-1] and pos != len(act):
        return f"the output has {len(act) - pos} more line(s) than shown, from: {actual[pos]!r}"
    return None


def _first_difference(shown, actual, want, act) -> str:
    for i, (w, a) in enumerate(zip(want, act)):
        if w != a:
            return f"line {i + 1}: shown {shown[i]!r}\n   but got {actual[i]!r}"
    return f"the output has {len(act)} line(s) where {len(want)} are shown: {actual!r}"


# ---- running -----------------------------------------------------------------------------------------
LINKED = ("src", "examples", "tests", "tools", "pyproject.toml", "Makefile")


def workspace(tmp: Path) -> dict:
    """Link the checkout's folders into ``tmp`` (the docs' commands are typed at the top of a
    clone) and return the environment: this interpreter's ``bin`` first on PATH, src importable."""
    import os
    import sys

    for name in LINKED:
        (tmp / name).symlink_to(ROOT / name)
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["PYTHONPATH"] = str(ROOT / "src") + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["MPLBACKEND"] = "Agg"
    env["COLUMNS"] = "200"
    return env


def write_files(block: Block, folder: Path) -> None:
    """Write the ``doc-test file`` blocks of the block's document that stand above it into ``folder``."""
    for b in parse_blocks(block.path):
        if b.line < block.line and "file" in b.marks:
            (folder / b.marks["file"][0]).write_text("\n".join(b.body) + "\n", encoding="utf-8")


def run_command(cmd: str, cwd: Path, env: dict, timeout: float | None = None):
    """Run one shell command: (exit code, stdout lines, stderr lines) as a terminal leaves them."""
    import subprocess

    proc = subprocess.run(
        ["bash", "-c", cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout
    )
    return proc.returncode, terminal_lines(proc.stdout), terminal_lines(proc.stderr)


def shown_stream(rc: int, out: list[str], err: list[str]) -> list[str]:
    """What a block shows of a command: its stdout, or for a command that fails its stderr too."""
    return out if rc == 0 else err + out


def update(block_ids: list[str]) -> None:
    """Rewrite the shown output of console blocks with what their commands print now.

    For refreshing a document after a change of output: ``python tests/docs/doc_blocks.py
    README.md:85 ...``.  Blocks whose output is elided (``...``), an excerpt, or has background
    commands are refused: edit those by hand.
    """
    import subprocess
    import tempfile

    blocks = {b.id: b for d in DOCUMENTS for b in parse_blocks(d)}
    chosen = sorted((blocks[i] for i in block_ids), key=lambda b: (str(b.path), -b.line))
    for b in chosen:  # from the end of each file, so that the earlier line numbers hold
        cmds = b.commands()
        if (
            b.lang != "console"
            or "excerpt" in b.marks
            or any(s.strip() == "..." for s in b.body)
            or any(c.background for c in cmds)
        ):
            raise SystemExit(f"{b.id}: elided, an excerpt, a background command or not console: by hand")
        new: list[str] = []
        with tempfile.TemporaryDirectory() as tmp:
            env = workspace(Path(tmp))
            write_files(b, Path(tmp))
            for cmd in b.marks.get("setup", []):
                subprocess.run(["bash", "-c", cmd], cwd=tmp, env=env, check=True)
            i = 0
            for c in cmds:
                while not b.body[i].startswith("$ "):
                    i += 1
                start = i
                i += 1
                while b.body[i - 1].endswith("\\"):
                    i += 1
                new += b.body[start:i]  # the command as written, continuations included
                new += shown_stream(*run_command(c.cmd, Path(tmp), env))
        text = b.path.read_text(encoding="utf-8").split("\n")
        text[b.line : b.line + len(b.body)] = new
        b.path.write_text("\n".join(text), encoding="utf-8")
        print(f"{b.id}: {len(b.body)} -> {len(new)} lines")


if __name__ == "__main__":
    import sys

    update(sys.argv[1:])
