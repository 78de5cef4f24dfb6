format_version: 1
name: fr079
source: fr079/fr079.clf (the Freiburg building 079 log, SICK LMS interlaced at 0.5 deg; ../shared/data)
truth: per-pair reference from the scans
laser:
  beams:
    value: 360.0
    spread: 0.0
    note: ''
  fov_deg:
    value: 179.99999999999997
    spread: 0.0
    note: ''
  range_min_m:
    value: 0.0
    spread: 0.0
    note: ''
  range_max_m:
    value: 81.91
    spread: 0.0
    note: ''
  range_limit_m:
    value: 36.62
    spread: 0.29
    note: ''
  rate_hz:
    value: 4.44016
    spread: 0.0113252
    note: ''
  stamp_jitter_s:
    value: 0.0353185
    spread: 0.000534848
    note: ''
  interlace_s:
    value: 0.012754180044710994
    spread: 0.0002256854977878822
    note: two interleaved sweeps
  sweep_time_s:
    value: 0.0
    spread: 0.0
    note: ''
  quantization_m:
    value: 0.01
    spread: 0.0
    note: ''
  noise_core_m:
    value: 0.0023019
    spread: 9.24012e-05
    note: 120 stationary pairs, 37287 range differences
  noise_tail_m:
    value: 0.0125011
    spread: 0.000273072
    note: ''
  noise_tail_share:
    value: 0.0498241
    spread: 0.0093475
    note: ''
  outlier_share:
    value: 0.00264167
    spread: 0.00247909
    note: ''
  mixed_pixel_share:
    value: 0.0699096
    spread: 0.00369196
    note: 263 of 3762 edge beams moved
  no_return_share:
    value: 0.020877
    spread: 0.00276303
    note: ''
  dropout_share_overall:
    value: 0.00114196
    spread: 0.000267591
    note: ''
  dropout_incidence_bands_deg:
  - 0.0
  - 50.0
  - 70.0
  - 90.0
  dropout_range_bands_m:
  - 0.0
  - 2.0
  - 5.0
  - 10.0
  - null
  dropout_share:
  - - 0.0006901170479308387
    - 0.0006132603897543011
    - 0.0016588290797303262
    - 0.00018867924528301886
  - - 0.0017838684938814978
    - 0.0007262108019993974
    - 0.002510460251046025
    - 0.0013991002709027118
  - - 0.00496257822712182
    - 0.001283620996089893
    - 0.0011904761904761906
    - 0.0035743883544121354
odometry:
  rate_hz:
    value: 4.44016
    spread: 0.0113252
    note: ''
  distance_scale:
    value: -0.0147012
    spread: 0.00071435
    note: ''
  drift_rad_per_m:
    value: -0.014214
    spread: 0.00308865
    note: ''
  turn_error:
    value: -0.0485347
    spread: 0.00066739
    note: ''
  heading_noise_rad:
    value: 0.00807196
    spread: 0.00206509
    note: ''
  distance_noise_m:
    value: 0.0156239
    spread: 0.000338864
    note: ''
  span_s: 0.22521699999970224
  stalls_per_km:
    value: 0.0
    spread: 0.0
    note: ''
  stall_length_s:
    value: null
    spread: null
    note: not measurable on this log
  time_offset_s:
    value: -0.112868
    spread: 0.014049
    note: ''
operator:
  speed_p50_mps:
    value: 0.454867
    spread: 0.000358816
    note: ''
  speed_p90_mps:
    value: 0.649286
    spread: 0.00781483
    note: ''
  turn_rate_p95_rad_s:
    value: 0.792972
    spread: 0.00678985
    note: ''
  in_place_turn_rate_rad_s:
    value: 0.61508
    spread: 0.00100454
    note: ''
  accel_p95_mps2:
    value: 0.533096
    spread: 0.0162786
    note: ''
  stop_share:
    value: 0.0910433
    spread: 0.000513847
    note: ''
scene:
  straight_share:
    value: 0.594097
    spread: 0.00959947
    note: ''
  off_axis_share:
    value: 0.262102
    spread: 0.0179622
    note: ''
simulator:
  turn_error: -0.0319803
  drift_rad_per_m: -0.0118567
  distance_scale: -0.0184984
  speed_scale: 1.93962
  refined_on: gen-office-1, seed 1, 300 s, 3 iterations
  residual:
    turn_error: -0.0096415
    drift_rad_per_m: -0.00596884
    distance_scale: -0.00154746
    speed_p50_mps: -0.0617613
