"""The compiled kernels import nothing from the Python-facing layers (architecture contract)."""

import ast
from pathlib import Path

import ironbird.core

CORE = Path(ironbird.core.__file__).parent
ALLOWED_TOP = {"math", "numba", "numpy", "__future__"}
# the compile policy digests the sources it binds the kernel cache to
ALLOWED_EXTRA = {"jit.py": {"hashlib", "pathlib", "llvmlite"}}


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                yield "ironbird.core." + (node.module or "")
            else:
                yield node.module


def test_core_modules_import_only_numerics_and_core():
    offenders = []
    for path in sorted(CORE.rglob("*.py")):
        rel = path.relative_to(CORE).as_posix()
        for name in _imports(path):
            top = name.split(".")[0]
            if (
                top in ALLOWED_TOP | ALLOWED_EXTRA.get(rel, set())
                or name == "ironbird.core"
                or name.startswith("ironbird.core.")
            ):
                continue
            offenders.append(f"{rel}: {name}")
    assert offenders == []


def test_boundary_check_detects_a_forbidden_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("from ironbird.params import load_params\nimport tomllib\n")
    assert list(_imports(bad)) == ["ironbird.params", "tomllib"]


def test_the_eacu_state_blocks_match_core_eacu_order():
    """RT step and hifi model run the same EACU on blocks laid out in core.physics.eacu's order."""
    from ironbird.core import layout as L
    from ironbird.core.physics import eacu
    from ironbird.hifi import layout as H

    names = (
        "int_pos",
        "int_spd",
        "int_iq",
        "int_id",
        "aa_z1",
        "aa_z2",
        "sm_z1",
        "pos_sp",
        "spd_cmd",
        "spd_ref",
        "iq_cmd",
    )
    assert eacu.N_E == len(names)
    assert L.STATE_NAMES[L.S_EACU : L.S_EACU + eacu.N_E] == names
    assert H.CS_NAMES[H.CS_EACU : H.CS_EACU + eacu.N_E] == names
    assert L.KSTATE_NAMES[L.K_EACU : L.K_EACU + 3] == (
        "setpoint_countdown",
        "position_countdown",
        "speed_countdown",
    )
    assert (H.KS_EACU, H.KS_POS_CNT, H.KS_SPD_CNT) == (H.KS_SP_CNT, H.KS_SP_CNT + 1, H.KS_SP_CNT + 2)
