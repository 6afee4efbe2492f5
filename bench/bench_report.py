"""Report bench: cold install, warm, unchanged and one-new-session figures; page weight.

Works on a copy in a temporary folder (never on raw_logs/). Uses raw_logs/sample-je05-midtown when it
exists, else a rig campaign of the same design.

- cold install: ``hhvalid report`` in a fresh process with an empty numba cache (a temporary
  NUMBA_CACHE_DIR) and no report cache: every function compiled, every file decoded;
- warm: a fresh process, numba's cache warm, no report cache (a first report of a new campaign);
- unchanged: the same command again, nothing changed (in a fresh process, and in-process);
- new session: a new hybrid session driven by the rig with the sample's settings and another seed
  dropped in (``--copy`` drops in a byte copy of the last session instead, which check flags and
  discovery leaves out), in-process.

Prints its headline last:

    report_cold_install: value=X s
    report_warm: value=X s
    report_unchanged: value=X s
    report_new_session: value=X s
    report_page_max: value=X MB
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

from hhvalid.report.build import build_campaign_report

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "raw_logs" / "sample-je05-midtown"


def _campaign(work: Path) -> Path:
    dst = work / "raw_logs" / "campaign"
    if (SAMPLE / "campaign.toml").is_file():
        shutil.copytree(SAMPLE, dst)
        return dst
    from hhvalid.rig import synth_campaign

    print("sample campaign not found: building a rig campaign (warm-up + 3 cycles per session)")
    return Path(synth_campaign(dst, seed=0, cycles=3, rate_hz=100))


def drop_in_rig_session(campaign: Path, seed: int = 2022) -> str:
    """Add a new hybrid session driven by the rig with the sample's settings; the new id."""
    sys.path.insert(0, str(REPO / "scripts"))
    sys.path.insert(0, str(REPO))
    import make_sample_campaign as sample

    from hhvalid.rig import synth_campaign
    from tests.report.campaign_edit import drop_in_session as drop_in

    tmp = campaign.parent / "new-session"
    synth_campaign(tmp / "c", seed=seed, effects=sample.HIDDEN, rate_hz=sample.RATE_HZ, can_format="blf",
                   sessions=("hybrid",), cycles=3, cycle="je05-midtown", truth_path=tmp / "t.json",
                   step_s=0.002, vehicle="paper-truck", test_date="2026-06-02", dyno=sample.DYNO)
    m = tomllib.loads((campaign / "campaign.toml").read_text(encoding="utf-8"))
    new_id = f"hybrid-{sum(x['configuration'] == 'hybrid' for x in m['sessions']) + 1}"
    drop_in(campaign, like="hybrid-1", new_id=new_id, source=tmp / "c")
    shutil.rmtree(tmp)
    return new_id


def drop_in_session(campaign: Path) -> str:
    """Add a copy of the last session under a new id (the tests' campaign edit); the new id."""
    sys.path.insert(0, str(REPO))
    from tests.report.campaign_edit import drop_in_session as drop_in

    like = tomllib.loads((campaign / "campaign.toml").read_text(encoding="utf-8"))["sessions"][-1]["id"]
    new_id = f"{like}-rerun"
    drop_in(campaign, like=like, new_id=new_id)
    return new_id


def _cli_report(campaign: Path, reports: Path, numba_cache: Path | None) -> float:
    """Wall time of ``hhvalid report`` in a fresh process (imports and compilation included)."""
    env = dict(os.environ)
    env.pop("HHVALID_CACHE", None)  # the report cache beside these reports
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    t0 = time.perf_counter()
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-m", "hhvalid.cli", "report", str(campaign), "--reports-dir", str(reports)],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU of the command and of the compile process it starts: on a shared machine the honest figure
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
    print(f"  hhvalid report ({'numba cache ' + numba_cache.name if numba_cache else 'warm numba cache'}): "
          f"{wall:.1f} s wall, {cpu:.1f} s CPU (load average {os.getloadavg()[0]:.1f})", flush=True)
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    ap.add_argument("--copy", action="store_true", help="drop in a byte copy of the last session instead")
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-install run (numba cache kept)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="hhvalid-bench-report-"))
    try:
        campaign = _campaign(work)
        cold = float("nan")
        if not args.no_cold:
            cold = _cli_report(campaign, work / "reports-cold", work / "numba-cold")
        reports = work / "reports"
        warm = _cli_report(campaign, reports, None)
        unchanged_cli = _cli_report(campaign, reports, None)
        t0 = time.perf_counter()
        s1 = build_campaign_report(campaign, reports_root=reports)
        unchanged = time.perf_counter() - t0
        new_id = drop_in_session(campaign) if args.copy else drop_in_rig_session(campaign)
        t0 = time.perf_counter()
        s2 = build_campaign_report(campaign, reports_root=reports)
        new = time.perf_counter() - t0
        pages = sorted((reports / campaign.name).glob("*.html"))
        biggest = max(pages, key=lambda p: p.stat().st_size)
        print("unchanged: read back from report.json:", bool(s1.get("unchanged")))
        print("new session: stages", {k: (v["status"], round(v["seconds"] or 0, 1)) for k, v in s2["stages"].items()})
        print(f"new session {new_id!r} in the report: {('session-' + new_id + '.html') in {p.name for p in pages}}")
        print(f"unchanged re-run as a command (a fresh Python, imports included): {unchanged_cli:.2f} s")
        print(f"pages: {len(pages)}, largest {biggest.name} {biggest.stat().st_size / 1e6:.2f} MB "
              f"(plotly.js shared: {(reports / 'plotly.min.js').stat().st_size / 1e6:.2f} MB)")
        print(f"report_cold_install: value={cold:.1f} s")
        print(f"report_warm: value={warm:.1f} s")
        print(f"report_unchanged: value={unchanged:.2f} s")
        print(f"report_new_session: value={new:.1f} s")
        print(f"report_page_max: value={biggest.stat().st_size / 1e6:.2f} MB")
    finally:
        if args.keep:
            print("kept", work)
        else:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
