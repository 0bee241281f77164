"""Benchmark specs: a campaign spec (``docs/campaign.md``) plus a ``[benchmark]`` table.

::

    [benchmark]
    version = "1"                        # benchmark version: predictions must name it
    split_seed = 7                       # the fixed train/validation/test split of the units
    splits = { train = 0.5, validation = 0.2, test = 0.3 }   # shares of every stratum

    [benchmark.incipient]                # severity (unit of label_severity) at or below which
    EMDMD = 0.03                         # a fault is incipient (reported apart in the scores)

    [benchmark.prognosis]                # end-of-life thresholds of the growing faults
    EMTTS = 0.15                         # (label_severity unit); RUL = time to reach it

    [benchmark.sensors]                  # sensors the model does not quantise itself
    prbs_lsb = 2.0                       # PRBS amplitude, in LSB of each channel
    dc_current_lsb_a = 0.01              # DC-bus current sensor LSB
    temperature_lsb_k = 0.1              # winding temperature sensor LSB

The campaign part is any campaign spec without ``[record] signals`` (the benchmark records the
channels of :mod:`ironbird.phm.channels` and the truths) and without ``campaign.output_dir``
(the benchmark writes its campaign into ``DIR/campaign``).  One unit is one planned run: one
actuator with its own dispersed parameters and sensor-noise seed, flying one manoeuvre.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

from ironbird.campaign.spec import FAULTS, CampaignSpec, parse_spec
from ironbird.config import toml as tomlfile
from ironbird.errors import InputError, InputErrors, close_match
from ironbird.phm.channels import record_signals

FORMAT = "ironbird-phm-benchmark/1"
BENCHMARK_KEYS = (
    "version",
    "split_seed",
    "splits",
    "healthy_units_per_scenario",
    "incipient",
    "prognosis",
    "sensors",
)
SPLITS = ("train", "validation", "test")
SENSOR_KEYS = {
    "prbs_lsb": ("1", 0.0, 64.0),
    "dc_current_lsb_a": ("A", 1e-6, 10.0),
    "temperature_lsb_k": ("K", 1e-6, 10.0),
}
SENSOR_DEFAULTS = {"prbs_lsb": 2.0, "dc_current_lsb_a": 0.01, "temperature_lsb_k": 0.1}
#: the faults with a growth law (prognosis targets): severity grows after the onset
GROWING = ("EMDMD", "EMTTS", "MTBCKL", "REBCKL")


@dataclass(frozen=True)
class BenchmarkSpec:
    source: str
    name: str
    version: str
    split_seed: int
    splits: dict
    incipient: dict
    prognosis: dict
    sensors: dict
    campaign: CampaignSpec
    text: str
    healthy: CampaignSpec | None = None
    #: the healthy-only held-out set of this spec (:func:`load_benchmark_spec` with
    #: ``holdout_units_per_scenario``): its units per manoeuvre, all in the test split
    holdout: int | None = None

    def campaigns(self) -> list[tuple[str, CampaignSpec]]:
        """(unit id prefix, campaign): the main one and the extra healthy units ("h" prefix)."""
        return [("", self.campaign)] + ([("h", self.healthy)] if self.healthy is not None else [])

    def canonical(self) -> dict:
        return {
            "format": FORMAT,
            "name": self.name,
            "version": self.version,
            "split_seed": self.split_seed,
            "splits": self.splits,
            "incipient": dict(sorted(self.incipient.items())),
            "prognosis": dict(sorted(self.prognosis.items())),
            "sensors": dict(sorted(self.sensors.items())),
            "campaign_digest": self.campaign.digest,
            "healthy_campaign_digest": None if self.healthy is None else self.healthy.digest,
            **({} if self.holdout is None else {"holdout_units_per_scenario": self.holdout}),
        }

    @property
    def digest(self) -> str:
        """sha256 of :meth:`canonical` (which holds the campaign digest): same digest, same data."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def text_sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def _number(errs, source, key, raw, unit, lo, hi, lo_open=False):
    ok = isinstance(raw, (int, float)) and not isinstance(raw, bool) and math.isfinite(raw)
    if ok:
        ok = (raw > lo if lo_open else raw >= lo) and raw <= hi
    if not ok:
        errs.append(
            InputError(
                source,
                key,
                "must be a number in range",
                value=raw,
                unit=unit,
                allowed=f"{'(' if lo_open else '['}{lo:g}, {hi:g}]",
            )
        )
        return None
    return float(raw)


def _fault_table(errs, source, key, raw, allowed_codes, unit_of, hi_of):
    out = {}
    if not isinstance(raw, dict):
        errs.append(InputError(source, key, "must be a table of fault code = number", value=raw))
        return out
    for code, v in raw.items():
        if code not in allowed_codes:
            errs.append(
                InputError(
                    source,
                    f"{key}.{code}",
                    "unknown fault code here",
                    allowed=", ".join(allowed_codes),
                    suggestion=close_match(code, allowed_codes),
                )
            )
            continue
        x = _number(errs, source, f"{key}.{code}", v, unit_of(code), 0.0, hi_of(code))
        if x is not None:
            out[code] = x
    return out


#: the campaign seed of a held-out healthy set is the spec's plus this (the main campaign has the
#: seed, its extra healthy units the seed + 1): other dispersion draws and sensor-noise seeds
HOLDOUT_SEED_OFFSET = 2


def load_benchmark_spec(
    path: str | Path, out_dir: str | Path, *, holdout_units_per_scenario: int | None = None
) -> BenchmarkSpec:
    """Read and validate a benchmark spec; its campaign is written into ``out_dir/campaign``.
    Raises InputError / InputErrors naming the file, key, value, unit and allowed range.

    With ``holdout_units_per_scenario`` N: the spec's healthy-only held-out set instead -- N
    healthy units per manoeuvre with the spec's dispersion, sensor noise, manoeuvres and
    recording, drawn from the campaign seed + :data:`HOLDOUT_SEED_OFFSET` (no unit shares its
    draws with the benchmark's splits), every unit in the ``test`` split, named
    ``<name>-holdout``: the false-alarm rate of a detector trained on the benchmark, measured on
    enough healthy units to bound it (``docs/phm.md``)."""
    path = Path(path).expanduser()
    source = str(path)
    doc = dict(tomlfile.read_toml(path, "benchmark spec"))
    text = path.read_text(encoding="utf-8")
    errs: list[InputError] = []
    bench = doc.pop("benchmark", None)
    if not isinstance(bench, dict):
        raise InputError(
            source,
            "benchmark",
            "missing [benchmark] table" if bench is None else "must be a table",
            allowed=", ".join(BENCHMARK_KEYS),
        )
    for k in bench:
        if k not in BENCHMARK_KEYS:
            errs.append(
                InputError(
                    source,
                    f"benchmark.{k}",
                    "unknown key",
                    allowed=", ".join(BENCHMARK_KEYS),
                    suggestion=close_match(k, BENCHMARK_KEYS),
                )
            )
    version = bench.get("version")
    if not (isinstance(version, str) and version.strip()):
        errs.append(InputError(source, "benchmark.version", "must be a non-empty string", value=version))
    seed = bench.get("split_seed", 0)
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63):
        errs.append(
            InputError(
                source, "benchmark.split_seed", "must be a whole number", value=seed, allowed="[0, 2^63)"
            )
        )
    splits_raw = bench.get("splits", {"train": 0.5, "validation": 0.2, "test": 0.3})
    splits = {}
    if not isinstance(splits_raw, dict) or set(splits_raw) != set(SPLITS):
        errs.append(
            InputError(
                source,
                "benchmark.splits",
                "must give the shares of train, validation and test",
                value=splits_raw,
                allowed="{ train = 0.5, validation = 0.2, test = 0.3 }",
            )
        )
    else:
        for k in SPLITS:
            x = _number(errs, source, f"benchmark.splits.{k}", splits_raw[k], "1", 0.0, 1.0, lo_open=True)
            if x is not None:
                splits[k] = x
        if len(splits) == 3 and abs(sum(splits.values()) - 1.0) > 1e-9:
            errs.append(
                InputError(
                    source,
                    "benchmark.splits",
                    "the shares must add up to 1",
                    value=sum(splits.values()),
                    allowed="1",
                )
            )
    codes = tuple(FAULTS)
    incipient = _fault_table(
        errs,
        source,
        "benchmark.incipient",
        bench.get("incipient", {}),
        codes,
        lambda c: FAULTS[c].severity_unit,
        lambda c: 1.0,
    )
    prognosis = _fault_table(
        errs,
        source,
        "benchmark.prognosis",
        bench.get("prognosis", {}),
        GROWING,
        lambda c: FAULTS[c].severity_unit,
        lambda c: 1.0,
    )
    sensors = dict(SENSOR_DEFAULTS)
    sraw = bench.get("sensors", {})
    if not isinstance(sraw, dict):
        errs.append(InputError(source, "benchmark.sensors", "must be a table", value=sraw))
        sraw = {}
    for k, v in sraw.items():
        if k not in SENSOR_KEYS:
            errs.append(
                InputError(
                    source,
                    f"benchmark.sensors.{k}",
                    "unknown key",
                    allowed=", ".join(SENSOR_KEYS),
                    suggestion=close_match(k, SENSOR_KEYS),
                )
            )
            continue
        unit, lo, hi = SENSOR_KEYS[k]
        x = _number(errs, source, f"benchmark.sensors.{k}", v, unit, lo, hi)
        if x is not None:
            sensors[k] = x
    extra = bench.get("healthy_units_per_scenario", 0)
    if not (isinstance(extra, int) and not isinstance(extra, bool) and 0 <= extra <= 100000):
        errs.append(
            InputError(
                source,
                "benchmark.healthy_units_per_scenario",
                "must be a whole number",
                value=extra,
                allowed="[0, 100000]",
            )
        )
        extra = 0
    camp = doc.get("campaign")
    if isinstance(camp, dict) and "output_dir" in camp:
        errs.append(
            InputError(
                source,
                "campaign.output_dir",
                "set by the benchmark (DIR/campaign); remove it",
                value=camp["output_dir"],
            )
        )
    rec = doc.get("record")
    if isinstance(rec, dict) and "signals" in rec:
        errs.append(
            InputError(
                source,
                "record.signals",
                "set by the benchmark (the measured channels and the truths); remove it",
                value=rec["signals"],
            )
        )
    if holdout_units_per_scenario is not None and not (
        isinstance(holdout_units_per_scenario, int) and 1 <= holdout_units_per_scenario <= 100000
    ):
        errs.append(
            InputError(
                source,
                "--healthy-holdout",
                "must be a whole number of units per manoeuvre",
                value=holdout_units_per_scenario,
                allowed="[1, 100000]",
            )
        )
    if errs:
        raise InputErrors(errs) if len(errs) > 1 else errs[0]
    doc = dict(doc)
    if holdout_units_per_scenario is not None:
        base = doc.get("campaign") if isinstance(doc.get("campaign"), dict) else {}
        name = base.get("name", path.stem)
        doc["campaign"] = {
            **base,
            "name": f"{name}-holdout",
            "runs_per_case": holdout_units_per_scenario,
            "seed": (int(base.get("seed", 0)) + HOLDOUT_SEED_OFFSET) % 2**63,
        }
        doc["faults"] = {"types": ["healthy"]}
        extra = 0
        splits = {"train": 0.0, "validation": 0.0, "test": 1.0}
    doc["record"] = {**(rec if isinstance(rec, dict) else {}), "signals": list(record_signals())}
    out_dir = Path(out_dir).expanduser().absolute()
    campaign = parse_spec(
        doc, source, path.resolve().parent, default_name=path.stem, text=text, output_dir=out_dir / "campaign"
    )
    healthy = None
    if extra:
        hdoc = dict(doc)
        hdoc["campaign"] = {**doc["campaign"], "runs_per_case": extra, "name": f"{campaign.name}-healthy"}
        hdoc["campaign"]["seed"] = (campaign.seed + 1) % 2**63
        hdoc["faults"] = {"types": ["healthy"]}
        healthy = parse_spec(
            hdoc,
            source,
            path.resolve().parent,
            default_name=path.stem,
            text=text,
            output_dir=out_dir / "campaign-healthy",
        )
    return BenchmarkSpec(
        healthy=healthy,
        source=source,
        name=campaign.name,
        version=version,
        split_seed=int(seed),
        splits=splits,
        incipient=incipient,
        prognosis=prognosis,
        sensors=sensors,
        campaign=campaign,
        text=text,
        holdout=holdout_units_per_scenario,
    )
