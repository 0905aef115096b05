description: the advisor's predictions (current model) against the RMSE measured by placement runs, without rendering again
runner: estimation.repredict_placements
args: {results: [placements_iiwa_1cam.json, placements_iiwa_2cam.json, placements_panda_1cam.json, placements_panda_2cam.json]}
