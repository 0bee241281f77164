"""The block parser and the shape comparison of tests/docs/test_doc_commands.py catch what they should."""

import textwrap

import pytest
from doc_blocks import line_shape, parse_blocks, shape_mismatch, terminal_lines


def test_figures_may_vary_words_units_and_keys_may_not():
    shown = [
        "loop: 0.6 s simulated, 7200 steps in 0.008 s (73x real time)",
        '{"a": 1, "b": {"c": 2}}',
    ]
    assert (
        shape_mismatch(
            shown,
            [
                "loop: 0.6 s simulated, 7200 steps in 0.011 s (55x real time)",
                '{"b": {"c": 9.5}, "a": -3e-4}',
            ],
        )
        is None
    )
    assert shape_mismatch(shown[:1], ["loop: 0.6 ms simulated, 7200 steps in 0.011 s (55x real time)"])
    assert shape_mismatch(shown[1:], ['{"a": 1, "b": {"d": 2}}'])
    assert shape_mismatch(shown[1:], ['{"a": 1, "b": {"c": 2}, "e": 0}'])


def test_lines_count_unless_elided_or_an_excerpt():
    shown = ["head 1", "...", "tail 2"]
    assert shape_mismatch(shown, ["head 3", "x", "y", "tail 4"]) is None
    assert shape_mismatch(shown, ["head 3", "x", "tail 4", "more"])
    assert shape_mismatch(["a 1", "b 2"], ["a 1", "b 2", "c 3"])
    assert shape_mismatch(["a 1", "b 2"], ["a 1"])
    assert shape_mismatch(["a 1", "c 2"], ["a 1", "b", "c 3"], excerpt=True) is None
    assert shape_mismatch(["c 1", "a 2"], ["a 1", "b", "c 3"], excerpt=True)


def test_numbers_inside_names_stay():
    assert line_shape("level V14, 25 states") == line_shape("level V14, 26 states")
    assert line_shape("level V14") != line_shape("level V15")  # letters + digits: a name, kept
    assert line_shape("rig 3 x") == "rig # x" and line_shape("V22  x") == "V22 x"
    assert line_shape("guid {2d16d598-875d-28f8-f804-4969411318b2}") == "guid {uuid}"
    assert line_shape("dataset /tmp/x-1/balanced_dataset: 3 files") == "dataset .../balanced_dataset: # files"
    assert line_shape("wrote a/b.toml") == "wrote a/b.toml"


def test_a_carriage_return_overwrites_its_line():
    assert terminal_lines("progress 1\rprogress 2\rdone\nnext  \n\n") == ["done", "next"]


def test_blocks_carry_their_directives_and_commands(tmp_path):
    md = tmp_path / "x.md"
    md.write_text(
        textwrap.dedent("""\
        text
        <!-- doc-test slow: three words here -->
        <!-- doc-test setup: touch a -->
        ```console
        $ echo 1 \\
          2   # a comment
        1 2
        $ serve &
        ```
        ```
        plain
        ```
        """)
    )
    a, b = parse_blocks(md)
    assert (
        a.lang == "console"
        and a.line == 4
        and a.marks == {"slow": ["three words here"], "setup": ["touch a"]}
    )
    cmds = a.commands()
    assert [(c.cmd, c.shown, c.background) for c in cmds] == [
        ("echo 1 2", ["1 2"], False),
        ("serve", [], True),
    ]
    assert b.lang == "" and b.marks == {}
    md.write_text("<!-- doc-test skp: x -->\n```sh\nls\n```\n")
    with pytest.raises(ValueError, match="unknown doc-test directive 'skp'"):
        parse_blocks(md)
