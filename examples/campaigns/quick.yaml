# The smallest campaign worth a report: one world, two seeds, a static Dmax swept over two values = 4 trials of
# 10 simulated seconds each (about half a minute). Run it with
#   navscope campaign examples/campaigns/quick.yaml --out CAMPAIGN
#   navscope campaign-report CAMPAIGN
name: quick
worlds: [box-room]
seeds: [1, 2]
duration: 10
solutions: [encoder, vo-interp-at, vo-interp-dist]
sweep:
  vo.dmax: [0.3, 1.0]
metrics: [ate.rmse, final_error.pos_m, completeness]
thresholds: {ate.rmse: 0.5}
