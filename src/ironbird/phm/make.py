"""``ironbird phm make-benchmark``: a benchmark folder from a benchmark spec.

Layout::

    manifest.json                      name, version, digests, ironbird version, sha256 of every file
    benchmark.toml                     the spec as written
    splits.json                        split -> unit ids (a unit is in exactly one split)
    inputs/<split>/unit-<id>.parquet   t_s + the measurable channels (ironbird.phm.channels)
    labels/<split>/unit-<id>.parquet   t_s, fault, fault_active, severity + the truths
    labels/units.json                  per unit: class, scenario, onset, grid values, dispersed
                                       parameters, growth law, prognosis threshold and t_eol_s

Every file is a pure function of the spec (same spec, same bytes, with the same pyarrow).
"""

from __future__ import annotations

import hashlib
import json
import math
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from ironbird.campaign.spec import FAULTS, HEALTHY
from ironbird.errors import InputError
from ironbird.phm.channels import CHANNELS, TRUTHS, channel_seed, measure
from ironbird.phm.spec import GROWING, SPLITS, BenchmarkSpec, load_benchmark_spec

MANIFEST_FORMAT = "ironbird-phm-manifest/1"
#: files of a benchmark folder that the manifest does not hash (itself; the machine's timings)
UNHASHED = ("manifest.json", "generation.json")
K_BOLTZMANN_EV = 8.617333262e-5  # eV/K, as core.physics.faults


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def assign_splits(units, shares: dict, seed: int) -> dict[str, str]:
    """unit id -> split (``units``: (unit id, run) pairs).  Units are grouped into strata
    (scenario, fault, grid case); each stratum is shuffled with the split seed and cut by the
    shares (largest remainder), so every class and grid point appears in every split when its
    stratum is large enough."""
    strata: dict[str, list[str]] = {}
    for uid, r in units:
        key = json.dumps([r.scenario, r.fault, r.case], sort_keys=True, default=str)
        strata.setdefault(key, []).append(uid)
    out = {}
    for i, key in enumerate(sorted(strata)):
        ids = sorted(strata[key])
        rng = np.random.default_rng([seed, i])
        ids = [ids[k] for k in rng.permutation(len(ids))]
        n = len(ids)
        raw = [shares[s] * n for s in SPLITS]
        counts = [int(math.floor(x)) for x in raw]
        for k in sorted(range(3), key=lambda k: (raw[k] - counts[k], -k), reverse=True)[: n - sum(counts)]:
            counts[k] += 1
        # (a stratum too small for every split fills the largest shares first)
        order = [2, 0, 1]
        j = 0
        for k in order:
            for rid in ids[j : j + counts[k]]:
                out[rid] = SPLITS[k]
            j += counts[k]
    return out


def _crossing(t, y, thr) -> float | None:
    """First time ``y`` reaches ``thr`` (linear interpolation between records), or None."""
    idx = np.nonzero(y >= thr)[0]
    if idx.size == 0:
        return None
    k = int(idx[0])
    if k == 0:
        return float(t[0])
    y0, y1 = y[k - 1], y[k]
    return float(t[k - 1] + (thr - y0) / (y1 - y0) * (t[k] - t[k - 1]))


def growth_law(run, params, t, sev, truths) -> dict:
    """The unit's growth law with its parameters, the severity at onset and (for a prognosis
    threshold) the end-of-life time ``t_eol_s`` and where it comes from."""
    fs = run.fault_settings
    code = run.fault
    onset = fs["onset_s"]
    if code == "EMDMD":
        return {
            "kind": "linear",
            "equation": "s(t) = min(s0 + rate_per_s (t - onset_s), 0.95)",
            "s0": fs["severity"],
            "rate_per_s": fs.get("rate_per_s", 0.0),
            "onset_s": onset,
        }
    if code == "EMTTS":
        return {
            "kind": "arrhenius",
            "equation": "dW/dt = k_ref exp(-Ea/kB (1/T_w - 1/T_ref)) while W < W_max, W(onset_s) = W0",
            "W0": params["faults.tts_initial_fraction"],
            "W_max": params["faults.tts_max_fraction"],
            "k_ref_per_s": params["faults.tts_reference_growth_per_s"],
            "Ea_ev": params["faults.tts_activation_energy_ev"],
            "T_ref_k": params["faults.tts_reference_temperature_k"],
            "kB_ev_per_k": K_BOLTZMANN_EV,
            "temperature": "the true winding temperature (labels: winding_temperature_k)",
            "onset_s": onset,
        }
    if code in ("MTBCKL", "REBCKL"):
        return {
            "kind": "wear",
            "equation": "db/dt = k_w |v_rod| |F_rod| while b < b_max, b(onset_s) = 0 "
            "(wear above the healthy gap)",
            "k_w_m_per_j": params["faults.backlash_wear_rate_m_per_j"],
            "b_max_m": params["faults.backlash_max_m"] - params["kinematics.rod_end_backlash_m"],
            "onset_s": onset,
        }
    if code in ("MTEL", "EMSE"):
        return {
            "kind": "linear",
            "equation": "s(t) = s0 + rate_per_s (t - onset_s)",
            "s0": fs["severity"],
            "rate_per_s": fs.get("rate_per_s", 0.0),
            "onset_s": onset,
        }
    return {"kind": "step", "equation": "1 while the switch is open", "onset_s": onset}


def end_of_life(law: dict, code: str, thr: float, t, sev, truths) -> tuple[float | None, str]:
    """(t_eol_s, source): the first time the severity reaches ``thr``.  ``record``: inside the
    record (interpolated between records of the true severity); ``law``: past the record, from
    the growth law -- EMDMD exactly (linear), EMTTS with the winding temperature held at its last
    recorded value, the wear with the mean wear rate since the onset (the manoeuvre repeated);
    ``never``: the law stops below the threshold (W_max, b_max, zero rate)."""
    tc = _crossing(t, sev, thr)
    if tc is not None:
        return tc, "record"
    onset = law["onset_s"]
    t_end = float(t[-1])
    s_end = float(sev[-1])
    if code == "EMDMD":
        r = law["rate_per_s"]
        if r <= 0 or thr > 0.95:
            return None, "never"
        return onset + (thr - law["s0"]) / r, "law"
    if code == "EMTTS":
        if thr > law["W_max"]:
            return None, "never"
        tw = float(truths["winding_temperature_k"][-1])
        rate = law["k_ref_per_s"] * math.exp(
            -law["Ea_ev"] / K_BOLTZMANN_EV * (1.0 / tw - 1.0 / law["T_ref_k"])
        )
        if rate <= 0:
            return None, "never"
        return t_end + (thr - s_end) / rate, "law"
    if code in ("MTBCKL", "REBCKL"):
        if thr > law["b_max_m"] or t_end <= onset:
            return None, "never"
        rate = s_end / (t_end - onset)
        if rate <= 0:
            return None, "never"
        return t_end + (thr - s_end) / rate, "law"
    return None, "never"


def _write_parquet(path: Path, cols: dict, units: dict, meta: dict) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields, arrays = [], []
    for name, v in cols.items():
        v = np.asarray(v)
        if v.dtype.kind in "US":
            fields.append(pa.field(name, pa.dictionary(pa.int32(), pa.string()), nullable=False))
            arrays.append(pa.array(v.tolist(), pa.string()).dictionary_encode())
        elif v.dtype.kind == "b":
            fields.append(pa.field(name, pa.bool_(), nullable=False))
            arrays.append(pa.array(v, pa.bool_()))
        else:
            fields.append(
                pa.field(
                    name, pa.float64(), nullable=False, metadata={b"unit": units.get(name, "1").encode()}
                )
            )
            arrays.append(pa.array(v.astype(np.float64), pa.float64()))
    schema = pa.schema(fields, metadata={b"ironbird.phm": json.dumps(meta, sort_keys=True).encode()})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(pa.Table.from_arrays(arrays, schema=schema), tmp)
    tmp.replace(path)


def _jsonable(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def convert_run(spec: BenchmarkSpec, camp, uid: str, run, split: str, out: Path) -> dict:
    """Write one unit's input and label files; return its units.json entry."""
    import pyarrow.parquet as pq

    from ironbird.campaign.dataset import run_path
    from ironbird.campaign.plan import run_params

    table = pq.read_table(run_path(camp.output_dir, run))
    t = table.column("t_s").to_numpy()
    rec = {s: table.column(s).to_numpy() for s in table.column_names if s not in ("run_id", "t_s")}
    params = run_params(camp.params.values, run, f"benchmark {spec.name}")
    inputs = {"t_s": t}
    units = {"t_s": "s"}
    for ch in CHANNELS:
        inputs[ch.name] = measure(
            ch, rec[ch.source], params, spec.sensors, channel_seed(camp.seed, run.index, ch.name)
        )
        units[ch.name] = ch.unit
    meta_in = {
        "benchmark": spec.name,
        "version": spec.version,
        "unit": uid,
        "scenario": run.scenario,
        "record_rate_hz": camp.rate_hz,
    }
    _write_parquet(out / "inputs" / split / f"unit-{uid}.parquet", inputs, units, meta_in)
    sev = rec["label_severity"]
    truths = {k: rec[k] for k in TRUTHS}
    labels = {
        "t_s": t,
        "fault": np.asarray(rec["label_fault"]).astype(str),
        "fault_active": np.asarray(rec["label_fault_active"], dtype=bool),
        "severity": sev,
        **truths,
    }
    from ironbird.sim.batch import UNITS

    lunits = {
        "t_s": "s",
        "severity": FAULTS[run.fault].severity_unit if run.fault != HEALTHY else "1",
        **{k: UNITS[k] for k in TRUTHS},
    }
    _write_parquet(out / "labels" / split / f"unit-{uid}.parquet", labels, lunits, meta_in)
    entry = {
        "unit": uid,
        "split": split,
        "scenario": run.scenario,
        "fault": run.fault,
        "duration_s": float(t[-1] + (t[1] - t[0])) if t.size > 1 else run.duration_s,
        "case": run.case,
        "sampled": run.sampled,
        "params": run.params,
        "fault_settings": run.fault_settings,
        "severity_unit": lunits["severity"],
        "severity_final": float(sev[-1]) if run.fault != HEALTHY else 0.0,
    }
    if run.fault != HEALTHY:
        code = run.fault
        entry["onset_s"] = run.fault_settings["onset_s"]
        entry["incipient"] = bool(entry["severity_final"] <= spec.incipient.get(code, 0.0))
        law = growth_law(run, params, t, sev, truths)
        entry["growth_law"] = law
        if code in GROWING and code in spec.prognosis:
            thr = spec.prognosis[code]
            t_eol, src = end_of_life(law, code, thr, t, sev, truths)
            entry["prognosis"] = {"threshold": thr, "t_eol_s": t_eol, "source": src}
    else:
        entry["onset_s"] = None
        entry["incipient"] = False
    return entry


def make_benchmark(
    spec_path: str | Path,
    out: str | Path,
    *,
    workers: int | None = None,
    keep_campaign: bool = False,
    progress: bool = True,
    stream=None,
    healthy_holdout: int | None = None,
) -> dict:
    """Generate the benchmark of ``spec_path`` into ``out``; returns the manifest.  With
    ``healthy_holdout`` N: the spec's healthy-only held-out set of N units per manoeuvre instead
    (:func:`ironbird.phm.spec.load_benchmark_spec`; its manifest's ``holdout_of`` is the
    benchmark's digest)."""
    from ironbird._version import __version__
    from ironbird.campaign.execute import run_campaign
    from ironbird.campaign.plan import plan

    stream = stream if stream is not None else sys.stderr
    out = Path(out).expanduser().absolute()
    spec = load_benchmark_spec(spec_path, out, holdout_units_per_scenario=healthy_holdout)
    holdout_of = None if healthy_holdout is None else load_benchmark_spec(spec_path, out).digest
    if out.exists() and any(not p.name.startswith("campaign") for p in out.iterdir()):
        if not (out / "manifest.json").exists():
            raise InputError(str(out), "--out", "folder exists and is not a benchmark; choose an empty one")
        for sub in ("inputs", "labels"):
            shutil.rmtree(out / sub, ignore_errors=True)
    t0 = time.perf_counter()
    units = []
    executed = 0
    sim_s = 0.0
    for prefix, camp in spec.campaigns():
        camp_dir = camp.output_dir
        resume = (camp_dir / "manifest.json").exists()
        summary = run_campaign(camp, workers=workers, resume=resume, progress=progress, stream=stream)
        executed += int(summary.get("executed") or 0)
        runs = plan(camp)
        doc = json.loads((camp_dir / "manifest.json").read_text())
        status = {r["run_id"]: r["status"] for r in doc["runs"]}
        bad = [r.run_id for r in runs if status.get(r.run_id) != "done"]
        if bad:
            raise InputError(
                spec.source,
                "campaign",
                f"{len(bad)} of {len(runs)} runs of {camp.name} did not finish (failed or pending): "
                f"{', '.join(bad[:5])}; see {camp_dir}/failed/ (a benchmark needs every unit)",
            )
        units += [(prefix + r.run_id, camp, r) for r in runs]
        sim_s += sum(r.duration_s for r in runs)
    wall_sim = time.perf_counter() - t0
    split_of = assign_splits([(u, r) for u, _, r in units], spec.splits, spec.split_seed)
    entries = []
    for k, (uid, camp, run) in enumerate(units):
        entries.append(convert_run(spec, camp, uid, run, split_of[uid], out))
        if progress and (k + 1) % max(1, len(units) // 10) == 0:
            print(f"phm: converted {k + 1}/{len(units)} units", file=stream, flush=True)
    (out / "labels").mkdir(parents=True, exist_ok=True)
    text = json.dumps(_jsonable(entries), indent=1, sort_keys=True) + "\n"
    (out / "labels" / "units.json").write_text(text)
    splits = {s: sorted(u for u, v in split_of.items() if v == s) for s in SPLITS}
    (out / "splits.json").write_text(json.dumps(splits, indent=1) + "\n")
    (out / "benchmark.toml").write_text(spec.text)
    if not keep_campaign:
        for _, camp in spec.campaigns():
            shutil.rmtree(camp.output_dir, ignore_errors=True)
    files = {}
    for p in sorted(out.rglob("*")):
        rel = p.relative_to(out)
        if p.is_file() and p.name not in UNHASHED and not rel.parts[0].startswith("campaign"):
            files[str(rel)] = sha256_file(p)
    wall = time.perf_counter() - t0
    manifest = {
        "format": MANIFEST_FORMAT,
        "name": spec.name,
        "version": spec.version,
        "benchmark_digest": spec.digest,
        "spec_sha256": spec.text_sha256,
        "campaign_digests": [c.digest for _, c in spec.campaigns()],
        "ironbird_version": __version__,
        "units": len(units),
        "by_split": {s: len(v) for s, v in splits.items()},
        "by_fault": {c: sum(1 for _, _, r in units if r.fault == c) for c in spec.campaign.fault_types},
        "scenarios": [s.name for s in spec.campaign.scenarios],
        "record_rate_hz": spec.campaign.rate_hz,
        "channels": [c.name for c in CHANNELS],
        "simulated_s": sim_s,
        "files": files,
    }
    if holdout_of is not None:
        manifest["holdout_of"] = holdout_of
        manifest["holdout_units_per_scenario"] = healthy_holdout
    gen = {"wall_s": round(wall, 3), "campaign_wall_s": round(wall_sim, 3), "executed_runs": executed}
    gen["sim_seconds_per_wall_second"] = round(sim_s / wall_sim, 3) if executed == len(units) else None
    (out / "manifest.json").write_text(json.dumps(_jsonable(manifest), indent=1, sort_keys=True) + "\n")
    # the generation figures vary from machine to machine: beside the manifest, not in it
    (out / "generation.json").write_text(json.dumps(gen, indent=1) + "\n")
    manifest["generation"] = gen
    return manifest


def load_manifest(bench: str | Path) -> dict:
    p = Path(bench) / "manifest.json"
    if not p.exists():
        raise InputError(str(bench), "--benchmark", "not a benchmark folder (no manifest.json)")
    doc = json.loads(p.read_text())
    if doc.get("format") != MANIFEST_FORMAT:
        raise InputError(
            str(p), "format", "not a benchmark manifest", value=doc.get("format"), allowed=MANIFEST_FORMAT
        )
    return doc


def verify(bench: str | Path) -> list[str]:
    """Files whose sha256 differs from the manifest (or are missing)."""
    bench = Path(bench)
    doc = load_manifest(bench)
    bad = []
    for rel, h in doc["files"].items():
        p = bench / rel
        if not p.exists() or sha256_file(p) != h:
            bad.append(rel)
    return bad
