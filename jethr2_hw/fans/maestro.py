"""Pololu Maestro USB servo controller: the serial commands that set pulse widths.

Targets are in quarter-microseconds; 0 stops the pulses of a channel. Compact protocol
Set Target: 0x84, channel, target & 0x7F, (target >> 7) & 0x7F (1500 us on channel 0:
84 00 70 2E). Pololu protocol: 0xAA, device number, 0x04, channel, low, high. Set Multiple
Targets (Mini Maestro): 0x9F, count, first channel, low, high, ...
"""
SET_TARGET = 0x84
SET_MULTIPLE_TARGETS = 0x9F
POLOLU_START = 0xAA
DEFAULT_DEVICE = 12


def quarter_us(pulse_us):
    target = round(pulse_us * 4)
    if not 0 <= target <= 0x3FFF:
        raise ValueError(f'pulse {pulse_us} us does not fit the Maestro target range')
    return target


def set_target(channel, pulse_us, protocol='compact', device=DEFAULT_DEVICE):
    if not 0 <= channel <= 23:
        raise ValueError(f'channel {channel} is outside 0..23')
    target = quarter_us(pulse_us)
    low, high = target & 0x7F, (target >> 7) & 0x7F
    if protocol == 'compact':
        return bytes([SET_TARGET, channel, low, high])
    if protocol == 'pololu':
        return bytes([POLOLU_START, device, SET_TARGET & 0x7F, channel, low, high])
    raise ValueError(f'protocol must be compact or pololu, not {protocol!r}')


def set_multiple_targets(first_channel, pulses_us):
    data = [SET_MULTIPLE_TARGETS, len(pulses_us), first_channel]
    for pulse in pulses_us:
        target = quarter_us(pulse)
        data += [target & 0x7F, (target >> 7) & 0x7F]
    return bytes(data)


class MaestroBackend:
    """The output backend of fan_bridge for a Maestro: {fan: pulse us} -> Set Target bytes.
    Another backend (a DShot flight controller, DroneCAN) offers the same write() and
    name, and the node does not change."""

    name = 'maestro'

    def __init__(self, link, channels, protocol='compact', device=DEFAULT_DEVICE):
        self.link = link  # anything with write(bytes) -> bool (links.SerialLink)
        self.channels = dict(channels)
        self.protocol = protocol
        self.device = device

    def write(self, pulses_us):
        data = b''.join(set_target(self.channels[fan], pulse, self.protocol, self.device)
                        for fan, pulse in pulses_us.items())
        return self.link.write(data)
