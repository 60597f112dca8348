# Load-cell calibration of the four 90 mm fans: thrust [N] against ESC pulse [us], measured at
# reference_voltage_v on the 12S fan pack. Strictly rising; the first point is zero thrust (the idle
# pulse). Re-measure after changing a fan, an ESC or its throttle calibration.
reference_voltage_v: 48.0
fans:
  waist_front_fan:
    pulse_us: [1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 1900, 2000]
    thrust_n: [0.0, 0.54, 2.16, 4.8, 8.45, 13.06, 18.61, 25.06, 32.38, 40.54, 49.5]
  waist_rear_fan:
    pulse_us: [1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 1900, 2000]
    thrust_n: [0.0, 0.53, 2.11, 4.71, 8.28, 12.8, 18.24, 24.56, 31.74, 39.73, 48.51]
  left_foot_fan:
    pulse_us: [1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 1900, 2000]
    thrust_n: [0.0, 0.56, 2.2, 4.9, 8.62, 13.32, 18.98, 25.56, 33.03, 41.35, 50.49]
  right_foot_fan:
    pulse_us: [1000, 1100, 1200, 1300, 1400, 1500, 1600, 1700, 1800, 1900, 2000]
    thrust_n: [0.0, 0.54, 2.13, 4.75, 8.36, 12.93, 18.43, 24.81, 32.06, 40.14, 49.01]
