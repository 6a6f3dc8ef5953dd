"""What ac_trajectory counts and reports on /diagnostics (no ROS import)."""

from __future__ import annotations

from typing import Dict, List, Optional, Tuple

from ac_common.timeline import SECOND_PLANT, TIMELINE_CAUSES

OK, WARN, ERROR = 0, 1, 2  # DiagnosticStatus levels
INVALID = 'invalid'
REFUSAL_CAUSES = (INVALID,) + TIMELINE_CAUSES + (SECOND_PLANT,)


class TickHealth:
    """Ticks answered and refused (by cause) since the start and since the last report."""

    def __init__(self) -> None:
        self.answered = 0
        self.published = 0  # references, each stamp once (again only for a waiting plant)
        self.lead_steps = 0  # the lead in use (at least the plant's /clock period)
        self.refused: Dict[str, int] = {c: 0 for c in REFUSAL_CAUSES}
        self.refused_since_report = 0
        self.last_refusal = ''

    def refuse(self, cause: str, why: str) -> None:
        self.refused[cause] += 1
        self.refused_since_report += 1
        self.last_refusal = why

    def report(
        self, second_plant: Optional[str], reanchors: int, mode: str
    ) -> Tuple[int, str, List[Tuple[str, str]]]:
        """(level, message, values) of one report; the since-report count starts again.

        ERROR while a second plant publishes, WARN when ticks were refused, else OK.
        """
        if second_plant is not None:
            level, message = ERROR, f'{second_plant}; ticks are refused until one remains'
        elif self.refused_since_report:
            level, message = (
                WARN,
                (f'{self.refused_since_report} ticks refused; last: {self.last_refusal}'),
            )
        else:
            level, message = OK, f'{self.answered} ticks answered'
        values = [
            ('answered', str(self.answered)),
            ('references_published', str(self.published)),
            ('reference_lead_steps', str(self.lead_steps)),
            ('refused_since_report', str(self.refused_since_report)),
            ('last_refusal', self.last_refusal),
            ('reanchors', str(reanchors)),
            ('mode', mode),
            ('second_plant', second_plant or ''),
        ]
        values += [(f'refused_{cause}', str(n)) for cause, n in self.refused.items()]
        self.refused_since_report = 0
        return level, message, values
