"""Reports of the messages a signed link refused: a STATUSTEXT pair and a log line.

A link with a signing key refuses every message that is unsigned, badly signed or
replayed (:mod:`asr_autopilot.io.signing`), and counts them by type in its stats. This
turns new refusals into what the operator sees: at most one report per link every
``period_s`` of wall time, summing what was refused since the last one.
"""

from __future__ import annotations

from dataclasses import dataclass

from asr_autopilot.io.mavlink_io import LinkStats
from asr_autopilot.io.signing import category

REPORT_PERIOD_S = 5.0
"""Wall seconds between two reports of one link (a flood makes one report each)."""


@dataclass(frozen=True)
class Refusals:
    """What one link refused since its last report."""

    link: str
    unsigned: int
    bad_signature: int
    by_category: dict[str, int]
    by_type: dict[str, int]

    def status_texts(self) -> list[str]:
        """Two STATUSTEXTs of at most 50 characters: the counts, then what they were."""
        total = self.unsigned + self.bad_signature
        first = f"{self.link}: refused {total} unsigned/bad-signed"
        kinds = ", ".join(f"{name} {n}" for name, n in sorted(self.by_category.items()))
        return [first, f"refused: {kinds}"]

    def log_line(self) -> str:
        """One line for the process log, with every message type."""
        types = ", ".join(f"{name} x{n}" for name, n in sorted(self.by_type.items()))
        return (
            f"{self.link} link refused {self.unsigned} unsigned and {self.bad_signature} "
            f"badly signed or replayed messages: {types}"
        )


class RefusalReporter:
    """Turns a link's cumulative refusal counts into reports, rate-limited per link."""

    def __init__(self, period_s: float = REPORT_PERIOD_S) -> None:
        self.period_s = period_s
        self._seen: dict[str, LinkStats] = {}
        self._next_s: dict[str, float] = {}

    def check(self, link: str, stats: LinkStats, now_s: float) -> Refusals | None:
        """The refusals on ``link`` since its last report, if any and if one is due."""
        if stats.unsigned == 0 and stats.bad_signature == 0:
            return None
        if now_s < self._next_s.get(link, -float("inf")):
            return None
        seen = self._seen.get(link, LinkStats())
        unsigned = stats.unsigned - seen.unsigned
        bad = stats.bad_signature - seen.bad_signature
        if unsigned <= 0 and bad <= 0:
            return None
        by_type = {
            name: n - seen.refused.get(name, 0)
            for name, n in stats.refused.items()
            if n > seen.refused.get(name, 0)
        }
        by_category: dict[str, int] = {}
        for name, n in by_type.items():
            kind = category(name)
            by_category[kind] = by_category.get(kind, 0) + n
        snapshot = LinkStats()
        snapshot.add(stats)
        self._seen[link] = snapshot
        self._next_s[link] = now_s + self.period_s
        return Refusals(link, max(0, unsigned), max(0, bad), by_category, by_type)
