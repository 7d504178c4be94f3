"""``tribots soak`` in short: each fault once (the simulator SIGKILLed and restarted, the
controller SIGSTOPped for 300 ms, bad bytes at the endpoint, a stranger's hello) against the
real processes; the run survives all of them and its log holds every frame delivered.

The motor-stop latency is reported, not asserted here: it is the machine's scheduling as much
as the code's (the 150 ms target is for ``tribots soak`` on a quiet machine)."""

from tribots.evaluation.soak import FAULTS, SoakOptions, soak


def test_a_short_soak_survives_each_fault_once(tmp_path):
    d = soak(SoakOptions(seconds=0.0, gap_s=1.0, record=str(tmp_path)), say=lambda s: None)
    assert d["crashes"] == 0, d["crash_notes"]
    assert d["frames_lost"] == 0 and d["frames_delivered"] > 100
    assert d["faults"] == {f: {"injected": 1, "recovered": 1} for f in FAULTS}, d["fault_log"]
    assert d["motor_stop_ms"]["n"] == 1 and d["motor_stop_ms"]["max"] >= 100  # the watchdog's
    assert d["restarted_sims_rejoined"] == 1 and d["episodes_redone"] <= 1
    assert d["run_exit_code"] == 130 and d["episodes"] >= 4
    assert not any(r["welcomed"] for r in d["fault_log"] if r["fault"] == "takeover")
    assert (tmp_path / "soak.log").stat().st_size > 0
