"""ArrivalGaps: the largest gap of a stream per report period and since start."""
from jethr2_msgs_py.timing import ArrivalGaps

MS = 1_000_000


def test_the_largest_gap_per_period_and_since_start_and_the_rate():
    gaps = ArrivalGaps()
    assert gaps.report(0, 'imu') == {'imu_gap_max_ms': '0.00', 'imu_gap_max_since_start_ms': '0.00'}
    for t in (0, 4, 8, 30, 34):  # a 22 ms gap
        gaps.arrived(t * MS)
    assert gaps.report(40 * MS, 'imu') == {
        'imu_gap_max_ms': '22.00', 'imu_gap_max_since_start_ms': '22.00', 'imu_rate_hz': '125.0'}
    for t in (42, 46, 50):  # the 8 ms gap across the report counts in the new period
        gaps.arrived(t * MS)
    assert gaps.report(50 * MS, 'imu') == {
        'imu_gap_max_ms': '8.00', 'imu_gap_max_since_start_ms': '22.00', 'imu_rate_hz': '300.0'}
    assert gaps.report(60 * MS, 'imu')['imu_gap_max_ms'] == '0.00'  # silence is no gap
    assert gaps.report(60 * MS, 'imu')['imu_gap_max_since_start_ms'] == '22.00'
