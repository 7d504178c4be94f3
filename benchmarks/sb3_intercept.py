"""The anchor a user would pick instead of our Q-learning: Stable-Baselines3 DQN or PPO
trained on ``tribots/Intercept-v0`` and scored like ``tribots eval``.

Trains for ``--transitions`` (default 25 M, what our Q-learning uses) or ``--wall-seconds``
(default 3600), whichever ends first, on one core (``torch.set_num_threads(1)``); saves the
model; scores its greedy policy with the batch scorer on the standard test set (50,000
lattice cases, seed 2006) through the ``module:callable`` path ``tribots eval --policy``
takes; writes a JSON record and a markdown row.

Needs the ``rl`` extra (``pip install -e '.[rl]'``; not needed by the suite). Example:

    python benchmarks/sb3_intercept.py --algo dqn --wall-seconds 1500 --out /tmp/sb3-run

The saved model scores again with
``TRIBOTS_SB3_MODEL=/tmp/sb3-run/dqn.zip tribots eval --policy sb3_intercept:policy``
run from ``benchmarks/``.
"""

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

MODEL_ENV = "TRIBOTS_SB3_MODEL"
"""The saved model :data:`policy` plays (a path to an SB3 .zip)."""


def _load_model(path: str):
    from stable_baselines3 import DQN, PPO

    first = PPO if "ppo" in Path(path).stem.lower() else DQN
    for cls in (first, DQN if first is PPO else PPO):
        try:
            return cls.load(path, device="cpu")
        except Exception:  # noqa: BLE001  (the other algorithm's file)
            continue
    raise SystemExit(f"{path}: not a saved DQN or PPO model")


class SB3Policy:
    """The greedy action of a saved SB3 model, for the batch scorer: a ``batch`` callable
    from observations (n, 5) to actions (n,) (see ``tribots.learning.external``)."""

    batch = True

    def __init__(self) -> None:
        self._model = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self._model is None:
            path = os.environ.get(MODEL_ENV)
            if not path:
                raise SystemExit(f"set {MODEL_ENV} to the saved model's path")
            self._model = _load_model(path)
        actions, _ = self._model.predict(np.asarray(obs, dtype=np.float64), deterministic=True)
        return np.asarray(actions).reshape(-1)


policy = SB3Policy()
"""``sb3_intercept:policy``: the model named by ``TRIBOTS_SB3_MODEL``."""


def numba_vec_env(preset: str, n_envs: int, seed: int):
    """The numba vector environment as an SB3 ``VecEnv`` (its SAME_STEP autoreset is SB3's:
    ``terminal_observation``, ``TimeLimit.truncated`` and Monitor's ``episode`` in the infos)."""
    from gymnasium.vector import AutoresetMode
    from stable_baselines3.common.vec_env import VecEnv

    from tribots.envs.vector import InterceptVectorEnv

    class NumbaVecEnv(VecEnv):
        def __init__(self) -> None:
            self.venv = InterceptVectorEnv(n_envs, preset, autoreset_mode=AutoresetMode.SAME_STEP)
            self.render_mode = None
            super().__init__(
                n_envs, self.venv.single_observation_space, self.venv.single_action_space
            )
            self._ret = np.zeros(n_envs)
            self._len = np.zeros(n_envs, dtype=np.int64)
            self._t0 = time.perf_counter()
            self._actions = np.zeros(n_envs, dtype=np.int64)
            self._first = True

        def reset(self):
            s = self._seeds[0]
            obs, _ = self.venv.reset(seed=seed if self._first and s is None else s)
            self._first = False
            self._seeds = [None] * n_envs
            self._ret[:] = 0.0
            self._len[:] = 0
            return obs

        def step_async(self, actions) -> None:
            self._actions = np.asarray(actions, dtype=np.int64).reshape(n_envs)

        def step_wait(self):
            obs, r, te, tr, info = self.venv.step(self._actions)
            self._ret += r
            self._len += 1
            done = te | tr
            infos: list[dict] = [{} for _ in range(n_envs)]
            now = time.perf_counter() - self._t0
            for i in np.flatnonzero(done):
                infos[i] = {
                    "terminal_observation": info["final_obs"][i],
                    "TimeLimit.truncated": bool(tr[i] and not te[i]),
                    "episode": {"r": float(self._ret[i]), "l": int(self._len[i]), "t": now},
                }
            self._ret[done] = 0.0
            self._len[done] = 0
            return obs, r.astype(np.float32), done, infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name, indices=None):
            if attr_name == "render_mode":
                return [None] * n_envs
            return [getattr(self.venv, attr_name)] * len(self._indices(indices))

        def set_attr(self, attr_name, value, indices=None) -> None:
            setattr(self.venv, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise NotImplementedError("the numba vector env has no per-environment methods")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._indices(indices))

        def _indices(self, indices):
            if indices is None:
                return range(n_envs)
            return [indices] if isinstance(indices, int) else list(indices)

    return NumbaVecEnv()


def make_env(preset: str, n_envs: int, seed: int, vec: str = "dummy"):
    """The environments SB3 trains on: the numba vector environment through a thin ``VecEnv``
    adapter (``numba``), or SB3's DummyVecEnv of single ``tribots/Intercept-v0`` (``dummy``)."""
    if vec == "numba":
        return numba_vec_env(preset, n_envs, seed)
    import gymnasium as gym
    from stable_baselines3.common.env_util import make_vec_env

    import tribots.envs  # noqa: F401  (registers tribots/Intercept-v0)

    return make_vec_env(
        lambda: gym.make("tribots/Intercept-v0", preset=preset), n_envs=n_envs, seed=seed
    )


def make_model(algo: str, env, seed: int, transitions: int):
    """SB3's defaults but for the MDP's discount (0.92) and exploration over 2 M steps."""
    from stable_baselines3 import DQN, PPO

    if algo == "dqn":
        return DQN(
            "MlpPolicy",
            env,
            gamma=0.92,
            exploration_fraction=min(1.0, 2_000_000 / transitions),
            seed=seed,
            device="cpu",
            verbose=0,
        )
    return PPO("MlpPolicy", env, gamma=0.92, n_steps=256, seed=seed, device="cpu", verbose=0)


def budget_callback(wall_seconds: float, log_every: float, log):
    from stable_baselines3.common.callbacks import BaseCallback

    class Budget(BaseCallback):
        """Stops at the wall-time budget; a progress line every ``log_every`` seconds."""

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()
            self.last = self.t0

        def _on_step(self) -> bool:
            now = time.perf_counter()
            if now - self.last >= log_every:
                self.last = now
                el = now - self.t0
                log(
                    f"{self.num_timesteps:>12,} transitions  {el:7.0f} s  "
                    f"{self.num_timesteps / el:8,.0f}/s  "
                    f"{max(0.0, wall_seconds - el):6.0f} s left of the budget"
                )
            return now - self.t0 < wall_seconds

    return Budget()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", choices=("dqn", "ppo"), required=True)
    ap.add_argument("--preset", default="lattice")
    ap.add_argument("--transitions", type=int, default=25_000_000)
    ap.add_argument("--wall-seconds", type=float, default=3600.0)
    ap.add_argument("--n-envs", type=int, default=8)
    ap.add_argument(
        "--vec",
        choices=("dummy", "numba"),
        default="dummy",
        help="numba: the vector env through an adapter; dummy: SB3's DummyVecEnv of single envs",
    )
    ap.add_argument("--cases", type=int, default=50_000, help="test cases to score on")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("sb3-run"))
    ap.add_argument("--log-every", type=float, default=30.0, help="seconds between lines")
    args = ap.parse_args(argv)

    import stable_baselines3
    import torch

    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)

    def log(line: str) -> None:
        print(f"[{args.algo}] {line}", flush=True)

    env = make_env(args.preset, args.n_envs, args.seed, args.vec)
    model = make_model(args.algo, env, args.seed, args.transitions)
    log(f"training on {args.preset}: {args.transitions:,} transitions or {args.wall_seconds:g} s")
    t0 = time.perf_counter()
    model.learn(
        total_timesteps=args.transitions,
        callback=budget_callback(args.wall_seconds, args.log_every, log),
    )
    train_seconds = time.perf_counter() - t0
    transitions = int(model.num_timesteps)
    model_path = args.out / f"{args.algo}.zip"
    model.save(model_path)
    log(f"trained {transitions:,} transitions in {train_seconds:.0f} s; saved {model_path}")

    from sim.presets import get_preset
    from sim.scoring import score_policy
    from tribots.learning.policies import load_policy

    os.environ[MODEL_ENV] = str(model_path.resolve())
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    scored, _ = load_policy("sb3_intercept:policy")
    s = score_policy(scored, get_preset(args.preset), args.cases)
    record = {
        "algo": args.algo,
        "preset": args.preset,
        "transitions": transitions,
        "transitions_budget": args.transitions,
        "train_seconds": train_seconds,
        "wall_seconds_budget": args.wall_seconds,
        "n_envs": args.n_envs,
        "vec": args.vec,
        "seed": args.seed,
        "score": s.to_dict(),
        "model": str(model_path),
        "versions": {
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__,
            "python": platform.python_version(),
        },
    }
    (args.out / f"{args.algo}.json").write_text(json.dumps(record, indent=2) + "\n")
    row = (
        f"| SB3 {args.algo.upper()} | {100 * s.intercept:.1f}% | {s.mean_time:.2f} s | "
        f"{transitions / 1e6:.2f} M | {train_seconds:.0f} s |"
    )
    with open(args.out / "sb3.md", "a") as f:
        f.write(row + "\n")
    log(f"intercept {100 * s.intercept:.1f}% on {s.cases} {args.preset} cases: {row}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
