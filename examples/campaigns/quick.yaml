# The smallest campaign worth a report: one world, one seed, a static Dmax swept over two values = 2 trials of
# 6 simulated seconds each. Run it with
#   navscope campaign examples/campaigns/quick.yaml --out CAMPAIGN
#   navscope campaign-report CAMPAIGN
name: quick
worlds: [box-room]
seeds: [1]
duration: 6
solutions: [encoder, vo-interp-dist]
sweep:
  vo.dmax: [0.3, 1.0]
metrics: [ate_m.rmse, final_error.pos_m, completeness]
thresholds: {ate_m.rmse: 0.5}
