"""Write the shipped fault maps of the reference actuator: ``python -m ironbird.faults.generate``.

Outputs ``data/tts_map_reference.csv`` and ``data/eccentricity_map_reference.csv`` (one row per
grid point: the grid coordinates then the map values), regenerated and compared by the tests.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ironbird.faults.eccentricity_map import E_MAX, N_ANGLE, N_SEVERITY, eccentricity_map_for
from ironbird.faults.tts_map import N_FRACTION, N_SPEED, tts_map_for

DATA = Path(__file__).with_name("data")
TTS_FILE = DATA / "tts_map_reference.csv"
ECC_FILE = DATA / "eccentricity_map_reference.csv"
TTS_HEADER = (
    "shorted_fraction [1],omega_e [rad/s],re_g_i [1],im_g_i [1],re_g_e [A/V],"
    "im_g_e [A/V],p_ii [W/A^2],p_ee [W/V^2],re_p_ie [W/(A*V)],im_p_ie [W/(A*V)]"
)
ECC_HEADER = (
    "eccentricity [1],theta_e [rad],dpsi_d [Wb],dpsi_q [Wb],ddpsi_d_dtheta [Wb/rad],ddpsi_q_dtheta [Wb/rad]"
)


def tts_rows(params) -> np.ndarray:
    table, w_max, we_max = tts_map_for(params)
    wf, we = np.meshgrid(np.linspace(0, w_max, N_FRACTION), np.linspace(0, we_max, N_SPEED), indexing="ij")
    return np.column_stack([wf.ravel(), we.ravel(), table.reshape(-1, table.shape[-1])])


def eccentricity_rows(params) -> np.ndarray:
    table = eccentricity_map_for(params)
    e, th = np.meshgrid(
        np.linspace(0, E_MAX, N_SEVERITY), np.arange(N_ANGLE) * 2 * np.pi / N_ANGLE, indexing="ij"
    )
    return np.column_stack([e.ravel(), th.ravel(), table.reshape(-1, table.shape[-1])])


def write(params=None, directory: Path = DATA) -> list[Path]:
    from ironbird.params import load_params

    params = params or load_params()
    directory.mkdir(parents=True, exist_ok=True)
    out = []
    for name, rows, header in (
        (TTS_FILE.name, tts_rows(params), TTS_HEADER),
        (ECC_FILE.name, eccentricity_rows(params), ECC_HEADER),
    ):
        path = directory / name
        np.savetxt(path, rows, delimiter=",", header=header, comments="", fmt="%.17g")
        out.append(path)
    return out


if __name__ == "__main__":
    for p in write(directory=Path(sys.argv[1]) if len(sys.argv) > 1 else DATA):
        print(f"wrote {p}")
