"""How regularly a periodic stream arrives, as a node reports it in its diagnostics: the
largest gap between two arrivals (wall time) in the last report period and since start,
and the arrival rate. A gap beyond the controller's IMU watchdog ends a flight, so the
figure that matters is the largest, not the mean. No ROS here."""
from __future__ import annotations


class ArrivalGaps:
    def __init__(self) -> None:
        self._last_ns: int | None = None
        self._window_start_ns: int | None = None
        self._window_count = 0
        self._window_max_ns = 0
        self.max_ns = 0  # since start

    def arrived(self, now_ns: int) -> None:
        """One arrival at now_ns (a steady clock)."""
        if self._last_ns is not None:
            gap = now_ns - self._last_ns
            self._window_max_ns = max(self._window_max_ns, gap)
            self.max_ns = max(self.max_ns, gap)
        else:
            self._window_start_ns = now_ns
        self._last_ns = now_ns
        self._window_count += 1

    def report(self, now_ns: int, prefix: str) -> dict[str, str]:
        """Diagnostic values of the period since the last report, which starts a new one.
        Only the gaps between arrivals count: silence after the last one is the watchdog's."""
        values = {f'{prefix}_gap_max_ms': f'{self._window_max_ns * 1e-6:.2f}',
                  f'{prefix}_gap_max_since_start_ms': f'{self.max_ns * 1e-6:.2f}'}
        if self._window_start_ns is not None and now_ns > self._window_start_ns:
            rate = self._window_count / ((now_ns - self._window_start_ns) * 1e-9)
            values[f'{prefix}_rate_hz'] = f'{rate:.1f}'
        self._window_start_ns = now_ns if self._last_ns is not None else None
        self._window_count = 0
        self._window_max_ns = 0
        return values
