"""Turning a ``--policy`` argument into a policy: a registered name or a policy file."""

from pathlib import Path

from sim import make_policy, policy_names
from sim.policies import Policy


def load_policy(spec: str) -> Policy:
    """Return the registered policy called ``spec``, or the policy stored in file ``spec``."""
    from tribots.cli import UsageError

    if spec in policy_names():
        return make_policy(spec)
    path = Path(spec)
    if not path.exists():
        raise UsageError(
            f"{spec!r} is neither a known policy ({', '.join(policy_names())}) nor a file"
        )
    raise UsageError(f"{spec}: learned policy files are not supported by this version yet")
