"""Every command shown in README.md and docs/*.md runs, and its output has the shape shown.

Each ``console``/``sh`` block is one test (id ``FILE:LINE``), run by bash in a fresh folder that
links the checkout's ``src``, ``examples``, ``tests`` and ``tools`` (the docs' commands are typed
at the top of a clone), with this interpreter's ``bin`` first on PATH.  The conventions and the
``<!-- doc-test ... -->`` directives: ``tests/docs/doc_blocks.py``.
"""

from __future__ import annotations

import subprocess

import pytest
from doc_blocks import (
    DOCUMENTS,
    RUN_LANGS,
    Block,
    parse_blocks,
    run_command,
    shape_mismatch,
    shown_stream,
    terminal_lines,
    workspace,
    write_files,
)

BLOCKS = [b for d in DOCUMENTS for b in parse_blocks(d)]
RUN = [b for b in BLOCKS if b.lang in RUN_LANGS]
TIMEOUT_S = 600


def _param(block: Block):
    marks = []
    if "skip" in block.marks:
        marks.append(pytest.mark.skip(reason="doc-test skip: " + "; ".join(block.marks["skip"])))
    if "slow" in block.marks:
        marks.append(pytest.mark.slow)
    if "realtime" in block.marks:
        marks.append(pytest.mark.realtime)
    return pytest.param(block, id=block.id, marks=marks)


def _background_output_of(block: Block) -> Block | None:
    after = BLOCKS[BLOCKS.index(block) + 1 :]
    for b in after:
        if b.path != block.path or b.lang in RUN_LANGS:
            return None
        if "background-output" in b.marks:
            return b
    return None


@pytest.mark.parametrize("block", [_param(b) for b in RUN])
def test_doc_block_runs_and_shows_its_output(block: Block, tmp_path):
    env = workspace(tmp_path)
    write_files(block, tmp_path)
    for cmd in block.marks.get("setup", []):
        proc = subprocess.run(["bash", "-c", cmd], cwd=tmp_path, env=env, capture_output=True, text=True)
        assert proc.returncode == 0, f"{block.id}: setup {cmd!r} failed:\n{proc.stdout}{proc.stderr}"
    excerpt = "excerpt" in block.marks
    background = []
    for c in block.commands():
        if c.background:
            log = (tmp_path / f"background-{len(background)}.log").open("w")
            background.append(
                (
                    c,
                    subprocess.Popen(["bash", "-c", c.cmd], cwd=tmp_path, env=env, stdout=log, stderr=log),
                    log,
                )
            )
            continue
        rc, out, err = run_command(c.cmd, tmp_path, env, TIMEOUT_S)
        actual = shown_stream(rc, out, err)
        shown_error = any("error:" in line for line in c.shown)
        assert (rc != 0) == shown_error, (
            f"{block.id}: {c.cmd!r} exited {rc} "
            f"({'an error is shown' if shown_error else 'no error is shown'}):\n"
            + "\n".join((err + out)[-60:])
        )
        if block.lang == "console":
            diff = shape_mismatch(c.shown, actual, excerpt)
            assert diff is None, f"{block.id}: {c.cmd!r}: {diff}\n--- output:\n" + "\n".join(actual[:60])
    shown_bg = _background_output_of(block)
    for i, (c, proc, log) in enumerate(background):
        rc = proc.wait(timeout=TIMEOUT_S)
        log.close()
        text = (tmp_path / f"background-{i}.log").read_text()
        assert rc == 0, f"{block.id}: background {c.cmd!r} exited {rc}:\n{text[-3000:]}"
        if shown_bg is not None and i == len(background) - 1:
            diff = shape_mismatch(shown_bg.body, terminal_lines(text), "excerpt" in shown_bg.marks)
            assert diff is None, f"{shown_bg.id} (output of {c.cmd!r}): {diff}\n--- output:\n{text[:4000]}"


def test_no_command_hides_in_a_block_that_is_not_run():
    hidden = [
        f"{b.id}: {line}"
        for b in BLOCKS
        if b.lang not in RUN_LANGS
        for line in b.body
        if line.startswith("$ ")
    ]
    assert hidden == [], "make these blocks ```console (or mark them doc-test skip)"


def test_the_docs_have_run_blocks_and_every_skip_says_why():
    assert len(RUN) >= 20
    for b in RUN:
        for reason in b.marks.get("skip", []) + b.marks.get("slow", []) + b.marks.get("realtime", []):
            assert len(reason.split()) >= 3, f"{b.id}: say why in a few words: {reason!r}"
