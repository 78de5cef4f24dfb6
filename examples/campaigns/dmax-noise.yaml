# Two built-in worlds x three seeds x a 2 x 2 sweep = 24 trials, each running five solutions. Run it with
#   navscope campaign examples/campaigns/dmax-noise.yaml --out campaign-dmax-noise
#   navscope campaign-report campaign-dmax-noise
name: dmax-noise
worlds: [box-room, corridor]
seeds: [1, 2, 3]
duration: 30                  # seconds simulated per trial
solutions: [encoder, ins, vo-nn-at, vo-interp-at, vo-nn-dist]
sweep:                        # the cartesian product of the lists
  vo.dmax: [0.3, 1.0]         # a navscope.icp.params.IcpParams field -> the VO configuration (static Dmax:
                              # it acts on the -dist variants; the -at ones choose theirs)
  laser.noise: [0.005, 0.02]  # laser.* / drive.* / floor.* -> the simulator's overrides
metrics: [ate_m.rmse, ate_m.max, rpe.seconds.trans_m.rmse, kitti.t_err_pct, completeness]
thresholds: {ate_m.rmse: 0.5}   # the report counts a solution past it as broken
timeout: 600                  # seconds; a trial past it is recorded as failed
