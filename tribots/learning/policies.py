"""Turning a ``--policy`` argument into a policy: a registered name, a policy file, or a
``module:callable`` trained outside (:mod:`tribots.learning.external`)."""

from pathlib import Path

from sim import make_policy, policy_names
from sim.policies import Policy
from tribots.core.policyfile import PolicyFileError, load_policy_file
from tribots.learning.batch_policy import LearnedPolicy
from tribots.learning.external import CallablePolicy, ExternalPolicyError, is_callable_spec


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
    if not path.exists() and is_callable_spec(spec):
        if lookahead:
            raise ValueError(f"--lookahead is for learned policies; {spec!r} does not plan")
        return CallablePolicy.load(spec), None
    if not path.exists():
        raise PolicyNotFound(
            f"{spec!r} is neither a known policy ({', '.join(policy_names())}), a file, "
            "nor a module:callable"
        )
    pf = load_policy_file(path)
    return LearnedPolicy.from_file(pf, name=path.name, lookahead=lookahead), pf.preset


__all__ = ["ExternalPolicyError", "PolicyFileError", "PolicyNotFound", "load_policy"]
