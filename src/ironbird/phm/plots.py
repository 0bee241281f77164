"""The baseline's plots: the confusion matrix and the detection rate against severity."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def plot_scores(res: dict, out_dir: str | Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    classes = res["diagnosis"]["classes"]
    m = np.array(res["diagnosis"]["all"]["confusion"])
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    norm = m / np.maximum(1, m.sum(axis=1, keepdims=True))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            if m[i, j]:
                ax.text(j, i, str(m[i, j]), ha="center", va="center", color="w" if norm[i, j] > 0.5 else "k")
    ax.set_xticks(range(len(classes)), classes, rotation=45)
    ax.set_yticks(range(len(classes)), classes)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    g = res["diagnosis"]
    ax.set_title(
        f"{res['benchmark']} v{res['version']} {res['split']}, all units: "
        f"accuracy {g['all']['accuracy']:.3f}, macro-F1 {g['all']['macro_f1']:.3f}\n"
        f"above incipient: macro-F1 {g['above_incipient']['macro_f1']:.3f}"
        + (
            f"; without {', '.join(g['above_incipient_observable']['without'])}: "
            f"{g['above_incipient_observable']['macro_f1']:.3f}"
            if "above_incipient_observable" in g
            else ""
        ),
        fontsize=9,
    )
    fig.tight_layout()
    p = out / f"phm-{res['benchmark']}-confusion.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    by = res["detection"]["by_severity"]
    faults = sorted({k.split(" ")[0] for k in by})
    for f in faults:
        rows = sorted((v["severity_final_mean"], v["rate"]) for k, v in by.items() if k.split(" ")[0] == f)
        sev = np.array([r[0] for r in rows])
        top = sev.max() if sev.max() > 0 else 1.0
        ax.plot(sev / top, [r[1] for r in rows], "o-", label=f"{f} (max {top:.3g})")
    ax.set_xlabel("mean final severity / largest of the class")
    ax.set_ylabel("detection rate")
    ax.set_ylim(-0.05, 1.05)
    d = res["detection"]
    ax.set_title(
        f"detection vs severity; false alarms {d['false_alarms']}/{d['healthy_units']} healthy units",
        fontsize=9,
    )
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    p = out / f"phm-{res['benchmark']}-detection.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    return paths
