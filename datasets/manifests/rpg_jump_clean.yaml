# The jump of rpg_fight_clean.yaml alone (single-clip ablations, e.g. benchmarks/ablations/jump_*.yaml).
# Paths are relative to this file and point into the team's real-data folder ../shared/data (ASAP: MIT).
motions:
  - file: ../../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
    skill: jump
    feet: clean
