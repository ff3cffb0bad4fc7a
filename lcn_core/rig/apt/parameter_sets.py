"""The KDC101's plain parameter sets: what a SET stores, a REQ answers with GET, and
MOT_SET_EEPROMPARAMS keeps over a power cycle (docs/apt.md, "Parameter sets").

Each set is a channel word followed by fixed fields; the emulator keeps the fields as a tuple.
The sets whose values drive the motion (velocity, jog, home) are the emulator's own typed
attributes and are not here; they persist the same way (:class:`Kdc101Model`).

The factory values are a Z812 on a KDC101 as Kinesis ships it, where known; where a real cube's
values were not at hand (the PID and the LED modes), the note says so in docs/apt.md.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from lcn_core.rig.apt.codec import CHANNEL, MsgId


@dataclass(frozen=True)
class ParameterSet:
    name: str
    set_id: int
    req_id: int
    get_id: int
    fields: str  # struct format of the fields after the channel word (little-endian)
    factory: tuple[int, ...]

    def pack(self, values: tuple[int, ...]) -> bytes:
        return struct.pack("<H" + self.fields, CHANNEL, *values)

    def unpack(self, data: bytes) -> tuple[int, ...]:
        """The fields of a SET's data; a SET shorter than the set is refused (ValueError)."""
        size = struct.calcsize("<H" + self.fields)
        if len(data or b"") < size:
            raise ValueError(f"{self.name}: {len(data or b'')} data bytes, needs {size}")
        return struct.unpack("<H" + self.fields, data[:size])[1:]


def z812_sets(travel_counts: int) -> tuple[ParameterSet, ...]:
    """The plain sets, with factory values for a Z812 of ``travel_counts`` counts of travel."""
    return (
        # CW hard limit, CCW hard limit (2: switch makes on contact), CW soft, CCW soft (counts),
        # soft limit mode (1: ignore the soft limits)
        ParameterSet(
            "LIMSWITCHPARAMS",
            MsgId.MOT_SET_LIMSWITCHPARAMS,
            MsgId.MOT_REQ_LIMSWITCHPARAMS,
            MsgId.MOT_GET_LIMSWITCHPARAMS,
            "HHIIH",
            (2, 2, travel_counts, 0, 1),
        ),
        ParameterSet(  # backlash distance, counts
            "GENMOVEPARAMS",
            MsgId.MOT_SET_GENMOVEPARAMS,
            MsgId.MOT_REQ_GENMOVEPARAMS,
            MsgId.MOT_GET_GENMOVEPARAMS,
            "i",
            (0,),
        ),
        ParameterSet(  # the relative move's distance, counts (MOT_MOVE_RELATIVE's short form)
            "MOVERELPARAMS",
            MsgId.MOT_SET_MOVERELPARAMS,
            MsgId.MOT_REQ_MOVERELPARAMS,
            MsgId.MOT_GET_MOVERELPARAMS,
            "i",
            (0,),
        ),
        ParameterSet(  # the absolute move's position, counts (MOT_MOVE_ABSOLUTE's short form)
            "MOVEABSPARAMS",
            MsgId.MOT_SET_MOVEABSPARAMS,
            MsgId.MOT_REQ_MOVEABSPARAMS,
            MsgId.MOT_GET_MOVEABSPARAMS,
            "i",
            (0,),
        ),
        ParameterSet(  # proportional, integral, differential, integral limit, filter-control mask
            "DCPIDPARAMS",
            MsgId.MOT_SET_DCPIDPARAMS,
            MsgId.MOT_REQ_DCPIDPARAMS,
            MsgId.MOT_GET_DCPIDPARAMS,
            "IIIIH",
            (435, 195, 993, 195, 0x0F),
        ),
        ParameterSet(  # LED mode bits: 1 flash on identify, 2 on a limit, 8 while moving
            "AVMODES",
            MsgId.MOT_SET_AVMODES,
            MsgId.MOT_REQ_AVMODES,
            MsgId.MOT_GET_AVMODES,
            "H",
            (0x0B,),
        ),
    )
