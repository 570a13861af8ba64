import primo

planner = primo.Planner(primo.Library.load("library"))
plan = planner.plan("scenarios/double_lane_change.toml")
print(plan.t.shape)
