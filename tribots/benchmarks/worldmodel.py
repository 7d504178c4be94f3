"""Benchmark of the world model on the simulator's noisy sensors (``tribots bench worldmodel``).

The robot is driven by the ``catch`` policy on the simulator's own observation, not on the
estimate, so that every filter setting is scored on the same motion. Errors are taken at the
frames' times against the true state then; on the ``delay`` preset also at the time the next
command takes effect, the estimate's time, with and without the forward prediction.
"""

import math
import time
from typing import Any

import numpy as np

from sim import Episode, get_preset, make_cases, make_policy
from sim.sensors import SensorModel, sense
from tribots.core.constants import CYCLE_DT
from tribots.core.model import wrap_angle
from tribots.core.state import BSPEED, BUX, BUY, BX, BY, HEADING, RVX, RVY, RX, RY
from tribots.core.types import DriveCommand, SensorFrame, WorldState
from worldmodel import WorldModel, WorldModelConfig

SETTLED = 0.4
"""Track age (s) from which a track counts as settled (past its start-up transient)."""


def _rmse(err: list[np.ndarray] | np.ndarray) -> float:
    e = np.asarray(err, dtype=float)
    if e.size == 0:
        return math.nan
    return float(np.sqrt(np.mean(np.sum(e.reshape(len(e), -1) ** 2, axis=1))))


def _ball_truth(row: np.ndarray) -> np.ndarray:
    s = row[BSPEED]
    return np.array([row[BX], row[BY], row[BUX] * s, row[BUY] * s])


def _run(preset_name: str, episodes: int, seed: int) -> dict:
    """Every figure of one preset, as lists of errors and timings (reduced by the caller)."""
    preset = get_preset(preset_name)
    policy = make_policy("catch")
    cfg = WorldModelConfig.for_preset(preset)
    active = np.ones(1, dtype=bool)
    r: dict[str, Any] = {
        k: []
        for k in (
            "ball",
            "settled",
            "raw_pos",
            "raw_pos_all",
            "fd",
            "fd_all",
            "common_filter",
            "common_fd",
            "nees",
            "nees_cycle",
            "robot_pos",
            "robot_vel",
            "robot_heading",
            "raw_pose",
            "raw_odo",
            "raw_heading",
            "robot_nees",
            "us",
            "pred_ball",
            "unpred_ball",
            "pred_robot",
            "unpred_robot",
        )
    }
    frames = confirmed = outliers = outliers_used = 0
    replays: list[list[tuple[SensorFrame | None, float, DriveCommand]]] = []
    for i, start in enumerate(make_cases(preset, episodes, seed)):
        ep = Episode(preset, start)
        policy.reset(preset, 1)
        sensors = SensorModel(noisy=True, seed=seed * 100_003 + i)
        wm = WorldModel(cfg)
        log: list[tuple[SensorFrame | None, float, DriveCommand]] = []
        replays.append(log)
        prev: tuple[float, np.ndarray, bool] | None = None  # (t, detection, is outlier)
        truth_at: dict[int, np.ndarray] = {}
        pending: list[tuple[int, WorldState, np.ndarray, np.ndarray]] = []
        while not ep.done:
            t_now = ep.cycle * CYCLE_DT
            truth_at[ep.cycle] = ep.state
            frame = sense(ep, sensors)
            t0 = time.perf_counter_ns()
            if frame is not None:
                wm.observe(frame)
            ws = wm.estimate(t_now)
            r["us"].append((time.perf_counter_ns() - t0) / 1000.0)
            obs = ep.observe()
            if frame is not None:
                frames += 1
                truth = _ball_truth(obs)
                bf = wm.ball
                if bf.confirmed:
                    confirmed += 1
                    e = bf.x - truth
                    r["ball"].append(e)
                    r["nees"].append(float(e @ np.linalg.solve(bf.P, e)))
                    r["nees_cycle"].append(ep.cycle)
                    if bf.t - bf.t_start >= SETTLED:
                        r["settled"].append(e)
                if frame.ball is not None:
                    z = np.array(frame.ball)
                    out = sensors.last_outlier
                    outliers += out
                    outliers_used += out and bf.last_outcome == "accepted"
                    r["raw_pos_all"].append(z - truth[:2])
                    if not out:
                        r["raw_pos"].append(z - truth[:2])
                    if prev is not None:
                        fd = (z - prev[1]) / (frame.t - prev[0])
                        r["fd_all"].append(fd - truth[2:])
                        if not (out or prev[2]):
                            r["fd"].append(fd - truth[2:])
                            if bf.confirmed:
                                r["common_fd"].append(fd - truth[2:])
                                r["common_filter"].append(bf.x[2:] - truth[2:])
                    prev = (frame.t, z, out)
                else:
                    prev = None
                rf = wm.robot
                if rf.ready:
                    s = rf.s
                    r["robot_pos"].append([s[0] - obs[RX], s[1] - obs[RY]])
                    r["robot_vel"].append([s[3] - obs[RVX], s[4] - obs[RVY]])
                    eh = wrap_angle(s[2] - obs[HEADING])
                    r["robot_heading"].append(eh)
                    er = np.array(
                        [s[0] - obs[RX], s[1] - obs[RY], eh, s[3] - obs[RVX], s[4] - obs[RVY]]
                    )
                    ws_cov = ws.robot_cov
                    if abs(ws.t - rf.t) < 1e-9 and ws_cov is not None:
                        r["robot_nees"].append(float(er @ np.linalg.solve(ws_cov, er)))
                if frame.robot_pose is not None:
                    p = frame.robot_pose
                    r["raw_pose"].append([p[0] - obs[RX], p[1] - obs[RY]])
                    r["raw_heading"].append(wrap_angle(p[2] - obs[HEADING]))
                o = frame.odometry
                r["raw_odo"].append([o[0] - obs[RVX], o[1] - obs[RVY]])
            if ws.ball is not None and ws.t > wm.last_t:
                k = round(ws.t / CYCLE_DT)
                unpred_robot = np.array(wm.robot.s[:2])
                pending.append((k, ws, wm.ball.x.copy(), unpred_robot))
            acc = policy.act(obs[None, :], active, ep.cycle)
            ax, ay = float(acc[0, 0]), float(acc[0, 1])
            cmd = DriveCommand(ax, ay)
            wm.command_issued(cmd, t_now)
            log.append((frame, t_now, cmd))
            ep.step(ax, ay)
        if ep.outcome == "timeout":
            truth_at[ep.cycle] = ep.state  # a touch ends mid-cycle, the time limit does not
        for k, ws, ball_then, robot_then in pending:
            if k not in truth_at:
                continue
            row = truth_at[k]
            tb = _ball_truth(row)
            r["pred_ball"].append([ws.ball.x - tb[0], ws.ball.y - tb[1]])
            r["unpred_ball"].append(ball_then[:2] - tb[:2])
            r["pred_robot"].append([ws.robot.x - row[RX], ws.robot.y - row[RY]])
            r["unpred_robot"].append(robot_then - np.array([row[RX], row[RY]]))
    r["counts"] = [frames, confirmed, outliers, outliers_used]
    r["horizon"] = cfg.observation_age + cfg.command_dead_time
    r["replay_us"] = _replay_p(cfg, replays)
    return r


def _replay_p(cfg: WorldModelConfig, replays: list, repeats: int = 3) -> list[float]:
    """p50 and p99 (us) of ``observe`` + ``estimate`` replaying the recorded cycles.

    Apart from the simulator and the policy, so the figure is the world model's own cost;
    the best of ``repeats`` replays, as for ``tribots bench sim``, so that another job on
    the machine does not decide it.
    """
    best: list[float] | None = None
    for _ in range(repeats):
        us = []
        for log in replays:
            wm = WorldModel(cfg)
            for frame, t_now, cmd in log:
                t0 = time.perf_counter_ns()
                if frame is not None:
                    wm.observe(frame)
                wm.estimate(t_now)
                us.append(time.perf_counter_ns() - t0)
                wm.command_issued(cmd, t_now)
        p = [float(v) / 1000.0 for v in np.percentile(us, [50, 99])]
        if best is None or p[1] < best[1]:
            best = p
    assert best is not None
    return best


def _nees_figures(nees: list[float], cycles: list[int], dof: int, runs: int) -> dict:
    from scipy.stats import chi2

    a = np.asarray(nees)
    c = np.asarray(cycles)
    lo, hi = chi2.ppf([0.025, 0.975], dof * runs) / runs
    inside = total = 0
    for k in np.unique(c):
        m = a[c == k]
        if len(m) < 10:
            continue
        klo, khi = chi2.ppf([0.025, 0.975], dof * len(m)) / len(m)
        total += 1
        inside += bool(klo <= m.mean() <= khi)
    return {
        "nees_mean": float(a.mean()),
        "nees_dof": dof,
        "nees_bounds_95": [float(lo), float(hi)],
        "nees_cycles_in_bounds": inside / total if total else math.nan,
        "nees_above_97_5": float(np.mean(a > chi2.ppf(0.975, dof))),
        "nees_below_2_5": float(np.mean(a < chi2.ppf(0.025, dof))),
    }


def bench_worldmodel(episodes: int = 200, seed: int = 5) -> dict:
    """Ball and robot errors of the filters against raw measurements, NEES, update cost.

    ``raw_pos_rmse`` and ``raw_vel_rmse`` (finite differences of consecutive detections)
    leave out the false detections, which a raw estimate could not: the fair comparison is
    against the raw data at its best. The ``_with_outliers`` figures keep them in.
    ``vel_rmse_ratio`` compares filter and finite differences on the same frames; the
    ``_settled`` figures leave out the first ``SETTLED`` seconds of each track. The update
    cost is that of ``observe`` + ``estimate``: ``update_us_*`` replaying the recorded frames
    and commands (best of three), ``update_us_p99_in_loop`` timed inside the simulation loop,
    between the simulator and the policy, which evict the caches.
    """
    t0 = time.perf_counter()
    r = _run("lattice", episodes, seed)
    frames, confirmed, outliers, used = r["counts"]
    us = np.asarray(r["us"])
    out = {
        "preset": "lattice",
        "noisy": True,
        "episodes": episodes,
        "frames": frames,
        "ball_pos_rmse": _rmse([e[:2] for e in r["ball"]]),
        "ball_vel_rmse": _rmse([e[2:] for e in r["ball"]]),
        "ball_pos_rmse_settled": _rmse([e[:2] for e in r["settled"]]),
        "ball_vel_rmse_settled": _rmse([e[2:] for e in r["settled"]]),
        "raw_pos_rmse": _rmse(r["raw_pos"]),
        "raw_vel_rmse": _rmse(r["fd"]),
        "raw_pos_rmse_with_outliers": _rmse(r["raw_pos_all"]),
        "raw_vel_rmse_with_outliers": _rmse(r["fd_all"]),
        "vel_rmse_ratio": _rmse(r["common_fd"]) / _rmse(r["common_filter"]),
        "ball_track_coverage": confirmed / frames if frames else math.nan,
        "outliers": outliers,
        "outliers_accepted": used,
    }
    out.update(_nees_figures(r["nees"], r["nees_cycle"], 4, episodes))
    out.update(
        {
            "robot_pos_rmse": _rmse(r["robot_pos"]),
            "raw_pose_pos_rmse": _rmse(r["raw_pose"]),
            "robot_vel_rmse": _rmse(r["robot_vel"]),
            "raw_odometry_rmse": _rmse(r["raw_odo"]),
            "robot_heading_rmse_deg": math.degrees(_rmse(r["robot_heading"])),
            "raw_heading_rmse_deg": math.degrees(_rmse(r["raw_heading"])),
            "robot_nees_mean": float(np.mean(r["robot_nees"])),
            "robot_nees_dof": 5,
            "update_us_p50": r["replay_us"][0],
            "update_us_p99": r["replay_us"][1],
            "update_us_p50_in_loop": float(np.percentile(us, 50)),
            "update_us_p99_in_loop": float(np.percentile(us, 99)),
        }
    )
    d = _run("delay", episodes // 2, seed + 1)
    out.update(
        {
            "delay_episodes": episodes // 2,
            "delay_horizon_s": d["horizon"],
            "delay_ball_pos_rmse": _rmse(d["pred_ball"]),
            "delay_ball_pos_rmse_uncompensated": _rmse(d["unpred_ball"]),
            "delay_robot_pos_rmse": _rmse(d["pred_robot"]),
            "delay_robot_pos_rmse_uncompensated": _rmse(d["unpred_robot"]),
            "delay_update_us_p50": d["replay_us"][0],
            "delay_update_us_p99": d["replay_us"][1],
            "seconds": time.perf_counter() - t0,
        }
    )
    return out
