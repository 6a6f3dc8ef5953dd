"""One copy of each message: the recorder's filter for re-sent samples (no rclpy import).

In lockstep the plant sends its pending state again when a peer matches late (and the
trajectory answers that tick again), so DDS delivers byte-identical copies of a message
that the loop published once.  A copy is recognised by its topic, its stamp (the header
stamp, or the value of a /clock message) and its bytes: a message byte-identical to one
recorded with the same stamp among the recent ones is dropped and counted.  A different
message with the same stamp (a second plant, say) is kept.

The stamp is read from the CDR bytes: after the 4-byte encapsulation header, a message
whose first field is a `std_msgs/Header` or a `builtin_interfaces/Time` starts with the
stamp's int32 sec and uint32 nanosec.  Other types have no stamp and are never filtered.
"""

from __future__ import annotations

import collections
from typing import Dict, List, Optional

STAMP_SLICE = slice(4, 12)  # encapsulation header, then Time {int32 sec; uint32 nanosec}
STAMPED_FIRST_FIELDS = ('std_msgs/Header', 'builtin_interfaces/Time')
RECENT_STAMPS = 256  # stamps remembered per topic (a re-sent copy follows its original closely)


def has_leading_stamp(msg_type) -> bool:
    """True when a ROS message class's first field is a Header or a Time."""
    fields = list(msg_type.get_fields_and_field_types().values())
    return bool(fields) and fields[0] in STAMPED_FIRST_FIELDS


class ResendFilter:
    """Per topic: admits a message unless an identical one with its stamp was admitted."""

    def __init__(self, recent: int = RECENT_STAMPS) -> None:
        self.recent = recent
        self.dropped = 0
        self._seen: 'collections.OrderedDict[bytes, List[bytes]]' = collections.OrderedDict()

    def admit(self, data: bytes) -> bool:
        """False for a byte-identical copy of a recent message with the same stamp."""
        if len(data) < STAMP_SLICE.stop:
            return True
        stamp = bytes(data[STAMP_SLICE])
        copies = self._seen.get(stamp)
        if copies is None:
            self._seen[stamp] = [data]
            if len(self._seen) > self.recent:
                self._seen.popitem(last=False)
            return True
        if data in copies:
            self.dropped += 1
            return False
        copies.append(data)  # same stamp, other content: evidence worth keeping
        return True


def dropped_by_topic(filters: Dict[str, Optional[ResendFilter]]) -> Dict[str, int]:
    """{topic: copies dropped} for the topics where any were."""
    return {t: f.dropped for t, f in filters.items() if f is not None and f.dropped}
