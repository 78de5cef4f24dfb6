format_version: 1
name: hokuyo
source: ccny-hokuyo/hokuyo-demo.bag (the CCNY Hokuyo URG-04LX bag, laser only; ../shared/data)
truth: 'vo-plicp-at stands in (no reference given: build one with `navscope reference
  RUN`)'
laser:
  beams:
    value: 681.0
    spread: 0.0
    note: ''
  fov_deg:
    value: 239.06250665252014
    spread: 0.0
    note: ''
  range_min_m:
    value: 0.019999999552965164
    spread: 0.0
    note: ''
  range_max_m:
    value: 5.599999904632568
    spread: 0.0
    note: ''
  range_limit_m:
    value: 5.468
    spread: 0.000999928
    note: ''
  rate_hz:
    value: 9.99958
    spread: 0.000250312
    note: ''
  stamp_jitter_s:
    value: 0.000264049
    spread: 6.59239e-05
    note: ''
  interlace_s:
    value: 0.0
    spread: null
    note: no encoder odometry for the turn rate
  sweep_time_s:
    value: 0.0664063
    spread: 0.0
    note: ''
  quantization_m:
    value: 0.001
    spread: 0.0
    note: ''
  noise_core_m:
    value: null
    spread: null
    note: only 1 stationary scan pairs (the robot never stands still with the truth
      trusted)
  noise_tail_m:
    value: null
    spread: null
    note: only 1 stationary scan pairs (the robot never stands still with the truth
      trusted)
  noise_tail_share:
    value: null
    spread: null
    note: only 1 stationary scan pairs (the robot never stands still with the truth
      trusted)
  outlier_share:
    value: null
    spread: null
    note: only 1 stationary scan pairs (the robot never stands still with the truth
      trusted)
  mixed_pixel_share:
    value: null
    spread: null
    note: only 1 stationary scan pairs
  no_return_share:
    value: 0.0544216
    spread: 0.0203785
    note: ''
  dropout_share_overall:
    value: 0.000402471
    spread: 2.65797e-05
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
  - - 0.00011740103459661738
    - 0.0006047548852855577
    - 0.003389830508474576
    - 0.0002634504634093651
  - - 0.000245057997059304
    - 0.0013971358714634998
    - 0.0005739487675205413
    - 0.0005739487675205413
  - - 0.0016574585635359116
    - 0.008204633204633204
    - 0.004038630377524144
    - 0.004038630377524144
odometry:
  rate_hz:
    value: null
    spread: null
    note: the log has no odometry
  distance_scale:
    value: null
    spread: null
    note: the log has no odometry
  drift_rad_per_m:
    value: null
    spread: null
    note: the log has no odometry
  turn_error:
    value: null
    spread: null
    note: the log has no odometry
  heading_noise_rad:
    value: null
    spread: null
    note: the log has no odometry
  distance_noise_m:
    value: null
    spread: null
    note: the log has no odometry
  span_s: 0.2
  stalls_per_km:
    value: null
    spread: null
    note: the log has no odometry
  stall_length_s:
    value: null
    spread: null
    note: the log has no odometry
  time_offset_s:
    value: null
    spread: null
    note: the log has no odometry
operator:
  speed_p50_mps:
    value: 0.183345
    spread: 0.0188979
    note: ''
  speed_p90_mps:
    value: 0.298387
    spread: 0.0389687
    note: ''
  turn_rate_p95_rad_s:
    value: 0.723993
    spread: 0.145984
    note: ''
  in_place_turn_rate_rad_s:
    value: 0.600374
    spread: null
    note: ''
  accel_p95_mps2:
    value: 0.17464
    spread: 0.0387008
    note: ''
  stop_share:
    value: 0.0696379
    spread: 0.0195531
    note: ''
scene:
  straight_share:
    value: 0.950439
    spread: 0.00123041
    note: ''
  off_axis_share:
    value: 0.133891
    spread: 0.0141495
    note: ''
simulator:
  turn_error: null
  drift_rad_per_m: null
  distance_scale: null
  speed_scale: 1.42286
  refined_on: gen-office-1, seed 1, 300 s, 3 iterations
  residual:
    speed_p50_mps: -0.00287134
