# ASAP's released jump-forward and kick clips with their feet cleaned at load, exactly as
# datasets/manifests/rpg_fight_clean.yaml holds them, so ASAP's experts (mimic_jump_forward_level1.onnx,
# mimic_kick_level1.onnx, in this order) are scored on the same references as rpgkit's jump and kick.
# Paths are relative to this file and point into the team's real-data folder ../shared/data (ASAP: MIT).
motions:
  - file: ../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_jump_forward_level1_filter_amass.pkl
    skill: jump
    feet: clean
  - file: ../../shared/data/asap/g1/0-motions_raw_tairantestbed_smpl_video_kick_level1_filter_amass.pkl
    skill: kick
    feet: clean
