"""What the checks of the conformance kit share while they run on one peer."""

from collections.abc import Callable
from dataclasses import dataclass, field

from drivers import protocol as P
from drivers.conformance.client import RawLink

Result = tuple[bool | None, str]


@dataclass
class Session:
    """What the checks share: how to open a link, the link in use, the peer's welcome, and
    what one check leaves for the next."""

    new_link: Callable[[], RawLink]
    timeout: float
    amend: Callable[[str, bool, str], None]
    """Change the result of a check already run (a later check can see it was wrong)."""
    link: RawLink = field(init=False)
    welcome: P.Welcome | None = None
    stranger: RawLink | None = None
    """A link that sent a command before hello (``hello_required``)."""
    stranger_seq: int = -1
    frames: list[tuple[float, P.Frame]] = field(default_factory=list)
    mark: int = 0
    """A position in the link's log, left by a check for the next."""
    t_last: float = 0.0
    """When the last command before the watchdog's silence was sent."""
    bad_seqs: set[int] = field(default_factory=set)

    @property
    def w(self) -> P.Welcome:
        assert self.welcome is not None
        return self.welcome
