"""The demo report: Markdown + PNG plots (matplotlib, Agg) of a recorded flight.

``write_report(dir, flight, server_stats, rig, icd, summary)`` writes ``report.md`` and
``surfaces.png`` (surface angles vs commands), ``servos.png``, ``currents.png`` (motor currents),
``power.png`` (DC power per actuator and in total), ``fault.png`` (the injected fault and its
signature against a healthy twin), ``timing.png`` (TET histogram, round-trip times), and returns
the path of ``report.md``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ironbird.link import icd as I
from ironbird.link.manoeuvres import group_of


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _col(res, icd, actuator, signal):
    for s in icd.outputs:
        if s.actuator == actuator and s.signal == signal:
            return res[s.name]
    for s in icd.inputs:
        if s.actuator == actuator and s.signal == signal:
            return res[s.name]
    return None


def _mark_faults(ax, faults):
    for f in faults:
        ax.axvline(f.time_s, color="crimson", lw=0.8, ls=":")


def command_angle(rod_cmd, rod, angle):
    """A rod position command mapped into a surface angle through the linkage: a cubic fit of the
    recorded (rod position -> surface angle) pairs."""
    ok = np.isfinite(rod) & np.isfinite(angle)
    if ok.sum() < 8 or np.ptp(rod[ok]) < 1e-6:
        slope = np.nanmedian(angle / np.where(rod == 0, np.nan, rod)) if ok.any() else 0.0
        return rod_cmd * (slope if np.isfinite(slope) else 0.0)
    # no higher degree than the distinct positions allow: a unit that held a few positions over
    # the run (a short demo) gave a rank-deficient cubic (numpy's RankWarning); the fit in a
    # scaled variable (Polynomial.fit maps the rod range onto [-1, 1])
    x, y = rod[ok], angle[ok]
    deg = min(3, np.unique(x).size - 1)
    return np.polynomial.Polynomial.fit(x, y, deg)(rod_cmd)


def twin_of(rig, name):
    """A healthy EMA of the same group with the same manoeuvre command (same loads), or None."""
    ref = next((a for a in rig.actuators if a.name == name), None)
    if ref is None:
        return None
    for a in rig.actuators:
        if (
            a.name != name
            and group_of(a.name) == group_of(name)
            and a.rod_position_m == ref.rod_position_m
            and a.command_amplitude_m == ref.command_amplitude_m
        ):
            return a.name
    return None


def fault_signature(t, iq_fault, iq_twin, t_fault, settle_s=0.5):
    """Least-squares slope of the faulty unit's q current against its twin's, before and after."""

    def slope(mask):
        x, y = iq_twin[mask], iq_fault[mask]
        ok = np.isfinite(x) & np.isfinite(y)
        x, y = x[ok], y[ok]
        if x.size < 10 or np.dot(x, x) == 0:
            return math.nan
        return float(np.dot(x, y) / np.dot(x, x))

    before = (t > max(0.5, t_fault - 8.0)) & (t < t_fault)
    after = t > t_fault + settle_s
    return slope(before), slope(after)


def write_report(out_dir, flight, server, rig, icd, summary) -> Path:
    plt = _plt()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res = flight.results
    t = res.time_s
    emas = [a.name for a in rig.actuators]
    servos = [s.name for s in rig.servos]
    faults = flight.faults
    figs = {}

    # 1. surface angles vs commands
    n = len(emas)
    if n:
        cols = 4
        rows = int(math.ceil(n / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(16, 2.6 * rows), sharex=True, squeeze=False)
        for ax, name in zip(axes.flat, emas):
            ang = _col(res, icd, name, "surface_angle")
            rod = _col(res, icd, name, "rod_position")
            cmd = _col(res, icd, name, "position_cmd")
            if ang is None:
                ax.set_visible(False)
                continue
            if cmd is not None and rod is not None:
                ax.plot(
                    t,
                    np.degrees(command_angle(cmd, rod, ang)),
                    color="0.55",
                    lw=1.2,
                    ls="--",
                    label="command",
                )
            ax.plot(t, np.degrees(ang), color="tab:blue", lw=1.0, label="surface")
            _mark_faults(ax, [f for f in faults if f.actuator == name])
            ax.set_title(name, fontsize=9)
            ax.grid(alpha=0.3)
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        axes.flat[0].legend(fontsize=8, loc="best")
        for ax in axes[:, 0]:
            ax.set_ylabel("deg")
        for ax in axes[-1]:
            ax.set_xlabel("time [s]")
        fig.suptitle(
            "Surface angles (returned by the server) vs commands (rod command through the linkage)",
            fontsize=11,
        )
        fig.tight_layout()
        figs["surfaces"] = _save(fig, out / "surfaces.png", plt)

    # 2. servos
    if servos:
        fig, ax = plt.subplots(figsize=(12, 4))
        for k, name in enumerate(servos):
            pos = _col(res, icd, name, "position")
            cmd = _col(res, icd, name, "position_cmd")
            if pos is None:
                continue
            c = f"C{k % 10}"
            if cmd is not None:
                ax.plot(t, cmd * 1e3, color=c, ls="--", lw=0.8)
            ax.plot(t, pos * 1e3, color=c, lw=1.0, label=name)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("position [mm]")
        ax.set_title("Simplified servos: position (solid) vs command (dashed)")
        ax.legend(fontsize=7, ncol=4)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        figs["servos"] = _save(fig, out / "servos.png", plt)

    # 3. motor currents
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    for k, name in enumerate(emas):
        iq = _col(res, icd, name, "i_q")
        if iq is not None:
            a1.plot(t, iq, lw=0.8, color=f"C{k % 10}", label=name)
        ia, ib, ic = (_col(res, icd, name, s) for s in ("i_a", "i_b", "i_c"))
        if ia is not None and ib is not None and ic is not None:
            amp = np.sqrt(2.0 / 3.0 * (ia**2 + ib**2 + ic**2))
            a2.plot(t, amp, lw=0.8, color=f"C{k % 10}")
    a1.set_ylabel("q-axis current [A]")
    a1.set_title("Motor currents of every EMA")
    a1.legend(fontsize=7, ncol=4)
    a2.set_ylabel("phase current amplitude [A]\nsqrt(2/3 (ia²+ib²+ic²))")
    a2.set_xlabel("time [s]")
    for ax in (a1, a2):
        _mark_faults(ax, faults)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["currents"] = _save(fig, out / "currents.png", plt)

    # 4. DC power
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(12, 7), sharex=True)
    total_ema = np.zeros_like(t)
    for k, name in enumerate(emas):
        p = _col(res, icd, name, "dc_power")
        if p is not None:
            a1.plot(t, p, lw=0.8, color=f"C{k % 10}", label=name)
            total_ema = total_ema + p
    total_srv = np.zeros_like(t)
    for name in servos:
        p = _col(res, icd, name, "power")
        if p is not None:
            total_srv = total_srv + p
    bus = _col(res, icd, I.BUS, "dc_power")
    a1.set_ylabel("DC power [W]")
    a1.set_title("DC power drawn by each EMA (the signal that drives the rig's electrical loads)")
    a1.legend(fontsize=7, ncol=4)
    a2.plot(t, total_ema / 1e3, label="EMAs", lw=1.0)
    a2.plot(t, total_srv / 1e3, label="servos", lw=1.0)
    if bus is not None:
        a2.plot(t, bus / 1e3, label="total (bus.dc_power)", lw=1.4, color="k")
    a2.set_ylabel("power [kW]")
    a2.set_xlabel("time [s]")
    a2.legend(fontsize=8)
    for ax in (a1, a2):
        _mark_faults(ax, faults)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["power"] = _save(fig, out / "power.png", plt)

    # 5. fault signature
    sig_text = []
    if faults:
        f = faults[0]
        twin = twin_of(rig, f.actuator)
        iqf = _col(res, icd, f.actuator, "i_q")
        pf = _col(res, icd, f.actuator, "dc_power")
        hm = _col(res, icd, f.actuator, "hinge_moment_applied")
        fig, axes = plt.subplots(3, 1, figsize=(12, 9), sharex=False)
        if iqf is not None:
            axes[0].plot(
                t,
                iqf,
                lw=0.9,
                color="crimson",
                label=f"{f.actuator} ({f.signal} {f.value:g} from {f.time_s:g} s)",
            )
        if pf is not None:
            axes[1].plot(t, pf, lw=0.9, color="crimson", label=f.actuator)
        if twin is not None:
            iqt = _col(res, icd, twin, "i_q")
            pt = _col(res, icd, twin, "dc_power")
            axes[0].plot(
                t, iqt, lw=0.9, color="tab:blue", label=f"{twin} (healthy twin, same command and loads)"
            )
            axes[1].plot(t, pt, lw=0.9, color="tab:blue", label=twin)
            if iqf is not None and iqt is not None:
                sb, sa = fault_signature(t, iqf, iqt, f.time_s)
                before = (t < f.time_s) & (t > 0.5)
                after = t > f.time_s + 0.5
                axes[2].plot(
                    iqt[before], iqf[before], ".", ms=2, color="tab:blue", label=f"before: slope {sb:.3f}"
                )
                axes[2].plot(
                    iqt[after], iqf[after], ".", ms=2, color="crimson", label=f"after: slope {sa:.3f}"
                )
                lim = np.nanmax(np.abs(iqt)) if np.isfinite(np.nanmax(np.abs(iqt))) else 1.0
                xs = np.array([-lim, lim])
                axes[2].plot(xs, xs, color="0.6", lw=0.8)
                if f.signal == "magnet_degradation" and f.value < 1:
                    axes[2].plot(
                        xs,
                        xs / (1 - f.value),
                        color="0.3",
                        lw=0.8,
                        ls="--",
                        label=f"1/(1 - {f.value:g}) = {1 / (1 - f.value):.3f}",
                    )
                axes[2].set_xlabel(f"{twin} i_q [A]")
                axes[2].set_ylabel(f"{f.actuator} i_q [A]")
                axes[2].legend(fontsize=8)
                pb = float(np.nanmean(np.abs(pf[before]))) if pf is not None else math.nan
                pa = float(np.nanmean(np.abs(pf[after]))) if pf is not None else math.nan
                ptb = float(np.nanmean(np.abs(pt[before]))) if pt is not None else math.nan
                pta = float(np.nanmean(np.abs(pt[after]))) if pt is not None else math.nan
                sig_text = [
                    f"- injected through the link at {f.time_s:g} s: `{f.actuator}.{f.signal}` = {f.value:g}",
                    f"- healthy twin with the same command and the same aerodynamic model: `{twin}`",
                    f"- q current of the faulty unit against the twin's (least-squares slope): "
                    f"{sb:.3f} before, {sa:.3f} after"
                    + (
                        f" (expected 1/(1 - {f.value:g}) = {1 / (1 - f.value):.3f}: the same torque from "
                        f"{(1 - f.value) * 100:.0f} % of the flux)"
                        if f.signal == "magnet_degradation"
                        else ""
                    ),
                    f"- mean |DC power|: faulty {pb:.1f} W -> {pa:.1f} W, twin {ptb:.1f} W -> {pta:.1f} W",
                ]
        if hm is not None:
            ax2 = axes[0].twinx()
            ax2.plot(t, hm, lw=0.6, color="0.6")
            ax2.set_ylabel("hinge moment [N*m]", color="0.4")
        axes[0].set_ylabel("i_q [A]")
        axes[0].set_title(f"Fault signature: {f.signal} on {f.actuator}")
        axes[1].set_ylabel("DC power [W]")
        axes[1].set_xlabel("time [s]")
        for ax in axes[:2]:
            _mark_faults(ax, [f])
            ax.legend(fontsize=8, loc="upper left")
            ax.grid(alpha=0.3)
        axes[2].grid(alpha=0.3)
        fig.tight_layout()
        figs["fault"] = _save(fig, out / "fault.png", plt)

    # 6. timing: TET histogram and round trip
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4))
    h = server.get("tet_frame_hist") or {}
    if h.get("counts"):
        edges = np.asarray(h["edges_us"])
        a1.bar(edges[:-1], h["counts"], width=np.diff(edges), align="edge", color="tab:blue")
        a1.set_yscale("log")
    ex = server["executive"]
    a1.set_xlabel("frame TET [us] (wake-up -> outputs sent)")
    a1.set_ylabel("frames")
    a1.set_title(
        f"Executive TET per 2 ms frame: mean {ex['tet_frame_us']['mean']:.0f} us, "
        f"max {ex['tet_frame_us']['max']:.0f} us",
        fontsize=10,
    )
    rtt = res["peer.rtt_us"] if "peer.rtt_us" in res else np.zeros(0)
    rtt = rtt[np.isfinite(rtt)]
    if rtt.size:
        a2.hist(rtt, bins=80, color="tab:green", log=True)
    a2.set_xlabel("round trip [us] (peer send -> echo received)")
    a2.set_title(
        f"Round trip: p50 {np.median(rtt) if rtt.size else math.nan:.0f} us ({rtt.size} echoes)", fontsize=10
    )
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    figs["timing"] = _save(fig, out / "timing.png", plt)

    md = _markdown(flight, server, rig, icd, summary, figs, sig_text)
    path = out / "report.md"
    path.write_text(md)
    return path


def _save(fig, path, plt) -> str:
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path.name


def _markdown(flight, server, rig, icd, summary, figs, sig_text) -> str:
    link = server["link"]
    ex = server["executive"]
    p = flight.peer
    r = summary["rtt_us"]
    t = summary["tet_frame_us"]
    reasons = ", ".join(f"{k} {v}" for k, v in link["malformed_reasons"].items() if v) or "none"

    def img(key, caption):
        return f"![{caption}]({figs[key]})\n" if key in figs else ""

    lines = [
        f"# ironbird demo: {flight.manoeuvre} on rig {rig.name}",
        "",
        f"{flight.elapsed_s:.1f} s of real-time flight: the virtual flight peer (this process) against "
        f"`ironbird serve` (a subprocess) over UDP loopback, VILLASnode binary datagrams at "
        f"{icd.frame_rate_hz:g} Hz: {icd.summary()}.  Rig: {len(rig.actuators)} full-level EMAs and "
        f"{len(rig.servos)} simplified servos.  Files: `flight.parquet` (every input sent and output "
        f"received, per frame), `server.json` (the server's statistics), `icd.toml`.",
        "",
        "## Summary",
        "",
        "| | |",
        "|---|---|",
        f"| input frames sent / received / lost / late | {summary['frames_sent']} / "
        f"{summary['frames_received']} / {summary['lost']} / {link['late']} |",
        f"| dropped by the server: malformed / foreign | {summary['malformed']} ({reasons}) / "
        f"{link['foreign']} |",
        f"| output frames sent / received by the peer | {link['sent']} / {p['received']} |",
        f"| round trip (peer send -> echo received) p50 / p99 / max | {r['p50']:.0f} / {r['p99']:.0f} /"
        f" {r['max']:.0f} us |",
        f"| executive TET per frame mean / p99 / max | {t['mean']:.0f} / {t['p99']:.0f} / "
        f"{t['max']:.0f} us (budget {ex['frame_period_us']:.0f} us) |",
        f"| overruns / skipped frames | {summary['overruns']} / {ex['skipped']} |",
        f"| TET per EMA step mean / p99 | {ex['tet_step_us']['mean']:.3f} / "
        f"{ex['tet_step_us']['p99']:.3f} us |",
        f"| scheduler | {ex['scheduler']} |",
        f"| safe state | entered {link['safe_entries']} time(s), {link['safe_frames']} frames "
        f"(the server starts before the peer: it waits in the safe state until the first frame) |",
        "",
        "The round trip is measured by the peer: each output frame echoes the sequence number and "
        "timestamp of the last input frame applied; RTT = kernel receive time of the first output "
        "frame carrying a new echo - send time of that input frame.  The peer phase-locks its sends "
        "to arrive ahead of the server's next frame, so the RTT is that lead plus the server's frame "
        "time.",
        "",
        "## Surface angles vs commands",
        "",
        img("surfaces", "surface angles"),
        img("servos", "servos"),
        "## Motor currents",
        "",
        img("currents", "motor currents"),
        "## DC power per actuator and in total",
        "",
        img("power", "DC power"),
    ]
    if "fault" in figs:
        lines += [
            "## Fault injected mid-flight and its signature",
            "",
            *sig_text,
            "",
            img("fault", "fault signature"),
        ]
    lines += [
        "## Timing and link",
        "",
        img("timing", "TET and RTT"),
        f"Executive: {ex['frames']} frames executed, overruns {ex['overruns']}, "
        f"skipped {ex['skipped']}, max lateness {ex['max_lateness_us']:.0f} us; "
        f"sleep overshoot p50 {ex['sleep_overshoot_us']['p50']:.0f} us.",
        f"Input age at the server (peer stamp -> applied, same clock): p50 "
        f"{link['input_age_us']['p50']:.0f} us, p99 {link['input_age_us']['p99']:.0f} us.",
        "",
    ]
    return "\n".join(lines)
