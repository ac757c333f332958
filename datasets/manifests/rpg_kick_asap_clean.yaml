# ASAP's released kick clip (G1 23-DOF, PHC-retargeted from video, MIT) as the kick skill, feet cleaned at
# load as in rpg_fight_clean.yaml; the clip ASAP's own expert mimic_kick_level1.onnx tracks (Table I row
# "asap" in benchmarks/results/eval_asap_tracking.md), for single-clip ablations (benchmarks/ablations/kick_*.yaml).
# Paths are relative to this file and point into the team's real-data folder ../shared/data (ASAP: MIT).
motions:
  - file: ../../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl
    skill: kick
    feet: clean
