format_version: 1
name: intel
source: intel-lab/intel.clf (the Intel Research Lab log, SICK LMS at 1 deg; ../shared/data)
truth: per-pair reference from the scans
laser:
  beams:
    value: 180.0
    spread: 0.0
    note: ''
  fov_deg:
    value: 180.0
    spread: 0.0
    note: ''
  range_min_m:
    value: 0.0
    spread: 0.0
    note: ''
  range_max_m:
    value: 81.83
    spread: 0.0
    note: ''
  range_limit_m:
    value: 25.56
    spread: 0.655
    note: ''
  rate_hz:
    value: 4.85286
    spread: 1.96391
    note: ''
  stamp_jitter_s:
    value: 0.0544647
    spread: 0.0299959
    note: ''
  interlace_s:
    value: 0.0
    spread: 3.206895364274074e-06
    note: one sweep
  sweep_time_s:
    value: 0.0
    spread: 0.0
    note: ''
  quantization_m:
    value: 0.01
    spread: 0.0
    note: ''
  noise_core_m:
    value: 0.0023717
    spread: 0.000209275
    note: 177 stationary pairs, 22734 range differences
  noise_tail_m:
    value: 0.0111141
    spread: 0.00196796
    note: ''
  noise_tail_share:
    value: 0.0473279
    spread: 0.00340429
    note: ''
  outlier_share:
    value: 0.00162752
    spread: 0.000182596
    note: ''
  mixed_pixel_share:
    value: 0.0182017
    spread: 0.0105376
    note: 100 of 5494 edge beams moved
  no_return_share:
    value: 0.037446
    spread: 0.00630704
    note: ''
  dropout_share_overall:
    value: 0.00208144
    spread: 0.000269945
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
  - - 0.0003790504883466525
    - 0.0028531111669533953
    - 0.004131727604004389
    - 0.029190463239960114
  - - 0.0013288605830780948
    - 0.0043895690524979976
    - 0.00250689395838556
    - 0.002666189496287018
  - - 0.005825329064389897
    - 0.002268915852816415
    - 0.004720306513409962
    - 0.004720306513409962
odometry:
  rate_hz:
    value: 4.85286
    spread: 1.96391
    note: ''
  distance_scale:
    value: 0.0209325
    spread: 0.0107023
    note: ''
  drift_rad_per_m:
    value: -0.0583758
    spread: 8.0439e-05
    note: ''
  turn_error:
    value: 0.000192796
    spread: 0.000573819
    note: ''
  heading_noise_rad:
    value: 0.00683758
    spread: 0.00164716
    note: ''
  distance_noise_m:
    value: 0.0071102
    spread: 0.0015057
    note: ''
  span_s: 0.20606398582458496
  stalls_per_km:
    value: 2.6264
    spread: 3.43172
    note: ''
  stall_length_s:
    value: 0.346518
    spread: null
    note: ''
  time_offset_s:
    value: null
    spread: null
    note: 'not measured: the scan stamps step backwards 420 times'
operator:
  speed_p50_mps:
    value: 0.174589
    spread: 0.0317831
    note: ''
  speed_p90_mps:
    value: 0.454651
    spread: 0.115463
    note: ''
  turn_rate_p95_rad_s:
    value: 0.577503
    spread: 0.0196001
    note: ''
  in_place_turn_rate_rad_s:
    value: 0.271107
    spread: 0.024901
    note: ''
  accel_p95_mps2:
    value: 0.467891
    spread: 0.106605
    note: ''
  stop_share:
    value: 0.114782
    spread: 0.0427248
    note: ''
scene:
  straight_share:
    value: 0.633333
    spread: 0.0471403
    note: ''
  off_axis_share:
    value: 0.0965844
    spread: 0.0272137
    note: ''
simulator:
  turn_error: -0.0147084
  drift_rad_per_m: -0.0572741
  distance_scale: 0.0183873
  speed_scale: 1.79335
  refined_on: gen-office-1, seed 1, 300 s, 3 iterations
  residual:
    turn_error: 0.000909903
    drift_rad_per_m: -0.00256153
    distance_scale: 0.00185044
    speed_p50_mps: 0.000107503
