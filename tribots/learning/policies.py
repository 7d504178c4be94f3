"""Turning a ``--policy`` argument into a policy: a registered name or a policy file."""

from pathlib import Path

from sim import make_policy, policy_names
from sim.policies import Policy
from tribots.core.policyfile import PolicyFileError, load_policy_file
from tribots.learning.batch_policy import LearnedPolicy


class PolicyNotFound(ValueError):
    """The argument names neither a registered policy nor a readable policy file."""


def load_policy(spec: str, lookahead: int = 0) -> tuple[Policy, str | None]:
    """Return the policy ``spec`` names and the preset it was trained on (None for baselines).

    A registered name (``naive``, ``catch``) wins over a file of the same name. A policy file
    plans ``lookahead`` actions ahead (0: greedy); a baseline does not plan, so asking it to
    is a ``ValueError``.
    """
    if spec in policy_names():
        if lookahead:
            raise ValueError(f"--lookahead is for learned policies; {spec!r} does not plan")
        return make_policy(spec), None
    path = Path(spec)
    if not path.exists():
        raise PolicyNotFound(
            f"{spec!r} is neither a known policy ({', '.join(policy_names())}) nor a file"
        )
    pf = load_policy_file(path)
    return LearnedPolicy.from_file(pf, name=path.name, lookahead=lookahead), pf.preset


__all__ = ["PolicyFileError", "PolicyNotFound", "load_policy"]
